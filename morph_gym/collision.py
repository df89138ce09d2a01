"""Collision checking: the vehicle's real shape against the solid part of every wall, continuously.

Geometry (docs/model.md, section 7). The vehicle is 16 segments: the body box's 12 edges and the
4 arms, at the actual roll, pitch and servo angles; arms are capsules of the propeller radius
``r_p``. A wall's solid is the slab ``|x - xc| <= t/2`` times the complement of its opening in
the y-z plane. :func:`segment_clearance` gives the exact minimum, over a segment, of the signed
distance to that solid (the distance when apart, minus the depth of the segment's deepest point
when inside); a capsule's value is its axis' value minus ``r_p``. :func:`pose_clearance` is the
smallest of these over the vehicle and the walls: ``clearance`` in the env's info, negative
exactly when some part of the vehicle is inside a wall.

Time (:func:`sweep_clearance`). Between two control samples the vehicle follows the simulator's
own motion: the centre on the cubic Hermite curve through both states, roll and pitch on the
first-order lag's exponential, each servo at ``servo_rate`` towards its target until it gets
there. No vehicle point moves faster than bounds computed from that path (:func:`motion_bound`),
so after checking a pose at clearance ``d`` the sweep can advance as long as no point can cover
the clearance, or as long as the slab distance and the rim margin of every segment cannot both
shrink to contact (conservative advancement), but at least ``tol / speed``. Hence no contact
deeper than ``tol / 2`` lies between two checks, whatever the speed, direction, capsule radius or
servo motion, and walls at least ``MIN_WALL_THICKNESS > 2 tol`` thick cannot be crossed between
checks. Far from every wall a single end-pose check is done. Nothing here depends on a
controller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morph_gym.arms import (quat_matrix, rotated_points, ARM_POINT0, N_BOX_EDGES, N_POINTS, N_SEGMENTS, SEGMENTS,
                            max_reach, vehicle_points, vehicle_reach)
from morph_gym.dynamics import P_ARM, P_H, P_L, P_PROP, P_TAU_P, P_TAU_R, P_W
from morph_gym.entrances import (CYLINDER, E_A, E_B, E_FRAME, E_GENERAL, E_NV, E_T, E_TYPE,
                                 E_VY, E_VZ, E_X, E_Y, E_Z, MAX_VERTICES, N_ECOLS, POLYGON)
from morph_gym.layout import (PO_ARMS, PO_POS, PO_QUAT, PO_VEL, S_ARMS, S_ATT, S_POS,
                              S_VEL)
from morph_gym.polygon import (point_in_polygon, polygon_margin, segment_crossings,
                               segment_distance_2d, segment_distance_3d)

__all__ = ["opening_margin", "point_clearance", "segment_clearance", "pose_clearance",
           "pose_check", "sweep_clearance", "motion_bound", "vehicle_clearance", "REFINE_PROBES"]

# Golden-section probes that refine the step's smallest clearance around the closest checked pose
# when it is below ACCURACY_RANGE (they only lower the reported value towards the true minimum;
# safety never depends on them).
REFINE_PROBES = 8
# Between two checked poses the clearance certainly stays above
# min(d - ACCURACY_ABS - ACCURACY_REL d, ACCURACY_RANGE) (d >= 0 the first pose's clearance), so
# in a step without contact the true minimum is at least
# min((1 - ACCURACY_REL) R - ACCURACY_ABS, ACCURACY_RANGE), R the reported one.
ACCURACY_ABS = 2e-4
ACCURACY_REL = 0.5
ACCURACY_RANGE = 0.05
# In contact the sweep advances by max(depth, CONTACT_STEP) / speed: it only measures the depth.
CONTACT_STEP = 5e-3
_GOLD = 0.3819660112501051          # 2 - golden ratio
_NEWTON_ITERS = 40


@njit(cache=True)
def opening_margin(y, z, e):
    """Signed distance in the y-z plane from ``(y, z)`` to the rim, positive inside the opening."""
    dy = abs(y - e[E_Y])
    dz = abs(z - e[E_Z])
    if e[E_TYPE] == CYLINDER:
        return e[E_A] - math.sqrt(dy * dy + dz * dz)
    oy = dy - e[E_A]
    oz = dz - e[E_B]
    if oy <= 0.0 and oz <= 0.0:
        return -max(oy, oz)
    oy = max(oy, 0.0)
    oz = max(oz, 0.0)
    return -math.sqrt(oy * oy + oz * oz)


@njit(cache=True)
def _combine(a, b):
    # the solid is a product (interval in x) x (set in y-z): distances combine like this
    if a <= 0.0 and b <= 0.0:
        return max(a, b)
    a = max(a, 0.0)
    b = max(b, 0.0)
    return math.sqrt(a * a + b * b)


@njit(cache=True)
def point_clearance(x, y, z, e):
    """Exact signed distance from a point to the wall's solid (negative inside the solid)."""
    return _combine(abs(x - e[E_X]) - 0.5 * e[E_T], opening_margin(y, z, e))


@njit(cache=True)
def _sd_at(s, lo, hi, ax, ay, az, dx, dy, dz, e):
    """Signed distance at parameter ``s`` of the segment, ``inf`` outside ``[lo, hi]``."""
    if not lo <= s <= hi:
        return np.inf
    return point_clearance(ax + s * dx, ay + s * dy, az + s * dz, e)


@njit(cache=True)
def _quad_candidates(qa, qb, qc, lo, hi, ax, ay, az, dx, dy, dz, e, best):
    """``best`` lowered by the signed distance at the real roots of ``qa s^2 + 2 qb s + qc`` in
    ``[lo, hi]`` and at the vertex (which catches a double root lost to rounding)."""
    scale = abs(qa) + abs(qb) + abs(qc)
    if abs(qa) <= 1e-14 * scale:
        if qb != 0.0:
            best = min(best, _sd_at(-0.5 * qc / qb, lo, hi, ax, ay, az, dx, dy, dz, e))
        return best
    v = -qb / qa
    best = min(best, _sd_at(v, lo, hi, ax, ay, az, dx, dy, dz, e))
    disc = qb * qb - qa * qc
    if disc > 0.0:
        w = math.sqrt(disc) / abs(qa)
        best = min(best, _sd_at(v - w, lo, hi, ax, ay, az, dx, dy, dz, e))
        best = min(best, _sd_at(v + w, lo, hi, ax, ay, az, dx, dy, dz, e))
    return best


@njit(cache=True)
def _inside_min(lo, hi, ax, ay, az, dx, dy, dz, e):
    """Exact minimum of the signed distance over the part ``[lo, hi]`` of a segment inside the slab.

    There it is ``max(alpha, beta)``: ``alpha = |x - xc| - t/2`` is convex along the segment (one
    kink, at ``x = xc``), the rim margin ``beta`` concave (the opening is convex). If the part's
    end points lie in the opening, so does the part, and the minimum is at an end. Otherwise the
    minimum of ``max(convex, concave)`` is at an end, at the kink or where ``alpha = beta``; those
    crossings solve linear or quadratic equations on each linear piece of ``alpha``.
    """
    bl = opening_margin(ay + lo * dy, az + lo * dz, e)
    bh = opening_margin(ay + hi * dy, az + hi * dz, e)
    if bl > 0.0 and bh > 0.0:
        return min(bl, bh)
    best = min(_sd_at(lo, lo, hi, ax, ay, az, dx, dy, dz, e),
               _sd_at(hi, lo, hi, ax, ay, az, dx, dy, dz, e))
    xc, h = e[E_X], 0.5 * e[E_T]
    if dx != 0.0:
        best = min(best, _sd_at((xc - ax) / dx, lo, hi, ax, ay, az, dx, dy, dz, e))
    y0, z0 = ay - e[E_Y], az - e[E_Z]
    ra, rb = e[E_A], e[E_B]
    for sx in (-1.0, 1.0):
        a0 = sx * (ax - xc) - h            # alpha = a0 + a1 s on this piece
        a1 = sx * dx
        if e[E_TYPE] == CYLINDER:
            # |P(s)|^2 = (r - alpha)^2, both sides >= 0 (alpha <= 0 in the slab)
            c0 = ra - a0
            best = _quad_candidates(dy * dy + dz * dz - a1 * a1, y0 * dy + z0 * dz + c0 * a1,
                                    y0 * y0 + z0 * z0 - c0 * c0, lo, hi, ax, ay, az, dx, dy, dz,
                                    e, best)
        else:
            # beta = min of the four half-plane margins, or minus the corner distance
            for c, d in ((ra - y0, -dy), (ra + y0, dy), (rb - z0, -dz), (rb + z0, dz)):
                if a1 != d:
                    best = min(best, _sd_at((c - a0) / (a1 - d), lo, hi, ax, ay, az, dx, dy,
                                            dz, e))
            for sy in (-1.0, 1.0):
                for sz in (-1.0, 1.0):
                    m0, m1 = sy * y0 - ra, sy * dy
                    n0, n1 = sz * z0 - rb, sz * dz
                    best = _quad_candidates(m1 * m1 + n1 * n1 - a1 * a1,
                                            m0 * m1 + n0 * n1 - a0 * a1,
                                            m0 * m0 + n0 * n0 - a0 * a0, lo, hi, ax, ay, az,
                                            dx, dy, dz, e, best)
    return best


@njit(cache=True)
def _halfplane_min(u0, u1, c, d, lo, hi):
    """Min over ``[lo, hi]`` of the convex ``(u0 + u1 s)^2 + max(c + d s, 0)^2``: at an end, at
    the hinge ``c + d s = 0`` or at the quadratic's vertex."""
    best = np.inf
    for s in (lo, hi):
        u = u0 + u1 * s
        m = max(c + d * s, 0.0)
        best = min(best, u * u + m * m)
    if d != 0.0:
        s = -c / d
        if lo < s < hi:
            u = u0 + u1 * s
            best = min(best, u * u)
    den = u1 * u1 + d * d
    if den > 0.0:
        s = -(u0 * u1 + c * d) / den
        if lo < s < hi:
            u = u0 + u1 * s
            m = max(c + d * s, 0.0)
            best = min(best, u * u + m * m)
    return best


@njit(cache=True)
def _rim_slope(t, us, k, rm2, E, r):
    # D2'(tau) / 2 for _rim_side_min
    rho = math.sqrt(rm2 + E * E * t * t)
    q = t / rho if rho > 0.0 else 1.0 / E
    return k * (us + k * t) - (r - rho) * E * E * q


@njit(cache=True)
def _rim_side_min(us, k, rm, E, r, ta, tb):
    """Min over ``tau in [ta, tb]`` (``0 <= ta < tb``, inside the disk) of the squared distance to
    the rim circle ``D2 = (us + k tau)^2 + (r - rho)^2``, ``rho = sqrt(rm^2 + E^2 tau^2)``.

    ``D2'' / 2 = k^2 + E^2 (1 - r rm^2 / rho^3)`` grows with ``tau``: ``D2`` is concave, then
    convex, so its minimum is at an end, at the inflection or at the one root of ``D2'`` in the
    convex part, where ``D2'`` increases and is convex: Newton from the right converges to it
    monotonically.
    """
    best = np.inf
    rm2 = rm * rm
    E2 = E * E
    tc = 0.0
    rc3 = r * rm2 * E2 / (k * k + E2)
    rc = rc3 ** (1.0 / 3.0)
    if rc > rm:
        tc = math.sqrt(rc * rc - rm2) / E
    tl = max(ta, tc)
    cands = (ta, tb, min(tl, tb))
    for t in cands:
        rho = math.sqrt(rm2 + E2 * t * t)
        u = us + k * t
        best = min(best, u * u + (r - rho) ** 2)
    if tl >= tb:
        return best
    if _rim_slope(tl, us, k, rm2, E, r) >= 0.0 or _rim_slope(tb, us, k, rm2, E, r) <= 0.0:
        return best
    t = tb
    for _ in range(_NEWTON_ITERS):
        rho = math.sqrt(rm2 + E2 * t * t)
        g2 = k * k + E2 * (1.0 - r * rm2 / (rho * rho * rho))
        if g2 <= 0.0:
            break
        tn = max(t - _rim_slope(t, us, k, rm2, E, r) / g2, tl)
        if abs(tn - t) <= 1e-12 * (1.0 + t):
            t = tn
            break
        t = tn
    rho = math.sqrt(rm2 + E2 * t * t)
    u = us + k * t
    return min(best, u * u + (r - rho) ** 2)


@njit(cache=True)
def _outside_min(lo, hi, u0, u1, y0, dy, z0, dz, e):
    """Exact minimum over ``[lo, hi]`` of the squared distance to the solid for a part of a
    segment in front of (or behind) the slab, ``u = u0 + u1 s >= 0`` its distance to the face.

    The nearest solid point is on the face, outside the opening: ``D^2 = u^2 + max(beta, 0)^2``.
    A rectangle's outside is the union of four half-planes, each giving a convex piecewise
    quadratic. A circle's: where the point projects outside the disk ``D = u`` (linear); inside it
    ``D`` is the distance to the rim circle, handled on each side of the line's point closest to
    the axis by :func:`_rim_side_min`.
    """
    ra = e[E_A]
    if e[E_TYPE] != CYLINDER:
        rb = e[E_B]
        best = _halfplane_min(u0, u1, ra - y0, -dy, lo, hi)
        best = min(best, _halfplane_min(u0, u1, ra + y0, dy, lo, hi))
        best = min(best, _halfplane_min(u0, u1, rb - z0, -dz, lo, hi))
        return min(best, _halfplane_min(u0, u1, rb + z0, dz, lo, hi))
    best = np.inf
    for s in (lo, hi):
        u = u0 + u1 * s
        m = max(ra - math.sqrt((y0 + s * dy) ** 2 + (z0 + s * dz) ** 2), 0.0)
        best = min(best, u * u + m * m)
    E2 = dy * dy + dz * dz
    if E2 <= 1e-24:
        return best                     # parallel to the axis: u is linear, rho constant
    ss = -(y0 * dy + z0 * dz) / E2      # closest to the axis
    ym, zm = y0 + ss * dy, z0 + ss * dz
    rm2 = ym * ym + zm * zm
    if rm2 >= ra * ra:
        return best                     # never over the disk: D = u, linear
    E = math.sqrt(E2)
    tr = math.sqrt(ra * ra - rm2) / E   # rho = r at ss +- tr
    for s in (ss - tr, ss + tr):        # leaving the disk: the linear part's ends
        if lo < s < hi:
            u = u0 + u1 * s
            best = min(best, u * u)
    us = u0 + u1 * ss
    rm = math.sqrt(rm2)
    ta, tb = max(lo - ss, 0.0), min(hi - ss, tr)
    if tb > ta:
        best = min(best, _rim_side_min(us, u1, rm, E, ra, ta, tb))
    ta, tb = max(ss - hi, 0.0), min(ss - lo, tr)
    if tb > ta:
        best = min(best, _rim_side_min(us, -u1, rm, E, ra, ta, tb))
    return best


@njit(cache=True)
def _segment_lower_bound(ax, bx, aa, ab, ba, bb, e):
    """A lower bound of a segment's signed distance from its end points' ``alpha`` (``aa``,
    ``ab``) and ``beta`` (``ba``, ``bb``): the distance is at least ``alpha`` (convex along the
    segment) and at least ``beta`` (concave: least at an end), and both combine outside the slab."""
    xc = e[E_X]
    amin = -0.5 * e[E_T] if (ax - xc) * (bx - xc) <= 0.0 else min(aa, ab)
    bmin = min(ba, bb)
    if amin > 0.0:
        bm = max(bmin, 0.0)
        return math.sqrt(amin * amin + bm * bm)
    return max(amin, bmin)


@njit(cache=True)
def _segment_pieces(ax, ay, az, bx, by, bz, e):
    """Exact minimum of the signed distance over the segment's parts in front of, inside and
    behind the slab (end points included)."""
    xc, h = e[E_X], 0.5 * e[E_T]
    dx, dy, dz = bx - ax, by - ay, bz - az
    y0, z0 = ay - e[E_Y], az - e[E_Z]
    x0, x1 = xc - h, xc + h
    if dx == 0.0:
        if abs(ax - xc) <= h:
            return _inside_min(0.0, 1.0, ax, ay, az, dx, dy, dz, e)
        return math.sqrt(_outside_min(0.0, 1.0, abs(ax - xc) - h, 0.0, y0, dy, z0, dz, e))
    best = np.inf
    sf, sb = (x0 - ax) / dx, (x1 - ax) / dx
    s_in, s_out = min(sf, sb), max(sf, sb)     # where the line enters and leaves the slab
    lo_in, hi_in = max(s_in, 0.0), min(s_out, 1.0)
    if lo_in <= hi_in:
        best = _inside_min(lo_in, hi_in, ax, ay, az, dx, dy, dz, e)
    if s_in > 0.0:                              # the part before the slab, from A
        face = x0 if dx > 0.0 else x1
        u0, u1 = abs(face - ax), -abs(dx)
        best = min(best, math.sqrt(_outside_min(0.0, min(s_in, 1.0), u0, u1, y0, dy, z0, dz,
                                                e)))
    if s_out < 1.0:                             # the part after it, to B
        face = x1 if dx > 0.0 else x0
        u0, u1 = (ax - face) * math.copysign(1.0, dx), abs(dx)   # u = 0 at s_out, then grows
        best = min(best, math.sqrt(_outside_min(max(s_out, 0.0), 1.0, u0, u1, y0, dy, z0, dz,
                                                e)))
    return best


@njit(cache=True)
def segment_clearance(ax, ay, az, bx, by, bz, e, cut):
    """Exact minimum over the segment ``A -> B`` of the signed distance to wall ``e``'s solid.

    Returns early, with a value ``>= cut``, when a lower bound shows the segment cannot come
    below ``cut`` (pass ``inf`` for the exact value in every case).
    """
    xc, h = e[E_X], 0.5 * e[E_T]
    aa, ab = abs(ax - xc) - h, abs(bx - xc) - h
    ba, bb = opening_margin(ay, az, e), opening_margin(by, bz, e)
    best = min(_combine(aa, ba), _combine(ab, bb))
    lb = _segment_lower_bound(ax, bx, aa, ab, ba, bb, e)
    if lb >= best or lb >= cut:
        return best
    return min(best, _segment_pieces(ax, ay, az, bx, by, bz, e))


@njit(cache=True)
def _wall_clearance(pts, prop, e, cut, geo):
    """Smallest signed distance of the vehicle's segments and capsules to one wall's solid, or a
    value of at least ``cut`` when none comes below it. ``geo`` (16 x 3) is scratch."""
    best = cut
    xc, h = e[E_X], 0.5 * e[E_T]
    near_sq = np.inf                      # least squared distance of the points without radius
    for i in range(N_POINTS):             # the points first: a tight bound to prune segments
        a = abs(pts[i, 0] - xc) - h
        b = opening_margin(pts[i, 1], pts[i, 2], e)
        geo[i, 0], geo[i, 1] = a, b
        r = prop if i >= ARM_POINT0 else 0.0
        if a <= 0.0 and b <= 0.0:
            best = min(best, max(a, b) - r)
        else:
            q = max(a, 0.0) ** 2 + max(b, 0.0) ** 2
            if r == 0.0:
                near_sq = min(near_sq, q)
            else:
                best = min(best, math.sqrt(q) - r)
    best = min(best, math.sqrt(near_sq))
    for m in range(N_SEGMENTS):
        r = prop if m >= N_BOX_EDGES else 0.0
        ia = SEGMENTS[m, 0]
        ib = SEGMENTS[m, 1]
        # skip the segment when a lower bound of its distance cannot beat best
        aa, ab, ba, bb = geo[ia, 0], geo[ib, 0], geo[ia, 1], geo[ib, 1]
        cap = best + r
        if (pts[ia, 0] - xc) * (pts[ib, 0] - xc) > 0.0 and aa > 0.0 and ab > 0.0:
            if cap <= 0.0:
                continue
            am, bm = min(aa, ab), max(min(ba, bb), 0.0)
            if am * am + bm * bm >= cap * cap:
                continue
            # on one side of the slab alpha is linear along the segment and beta at least its
            # chord (concave): the distance is at least that of (alpha, chord) to the solid
            if _halfplane_min(aa, ab - aa, ba, bb - ba, 0.0, 1.0) >= cap * cap:
                continue
        elif max(-h if (pts[ia, 0] - xc) * (pts[ib, 0] - xc) <= 0.0 else min(aa, ab),
                 min(ba, bb)) >= cap:
            continue
        best = min(best, _segment_pieces(pts[ia, 0], pts[ia, 1], pts[ia, 2], pts[ib, 0],
                                         pts[ib, 1], pts[ib, 2], e) - r)
    return best


@njit(cache=True)
def pose_clearance(pts, prop, ents, n_ent, cx, reach, geo):
    """Exact signed distance of the vehicle (points ``pts``, centre x ``cx``, every point within
    ``reach`` of the centre) to the nearest wall's solid; ``inf`` with no walls. ``geo`` (16 x 3)
    is scratch. A tilted or polygon wall (``E_GENERAL``) is checked in its own frame
    (:func:`_general_clearance`)."""
    best = np.inf
    local, row = _general_scratch(ents, n_ent)
    for k in range(n_ent):
        e = ents[k]
        if e[E_GENERAL] != 0.0:
            if _to_local(pts, e, local, row) - 0.5 * e[E_T] - reach >= best:
                continue
            best = min(best, _general_clearance(local, prop, row, best, geo))
            continue
        if max(abs(cx - e[E_X]) - 0.5 * e[E_T], 0.0) - reach >= best:
            continue                      # this wall cannot be the nearest
        best = min(best, _wall_clearance(pts, prop, e, best, geo))
    return best


# --- tilted and polygon walls ------------------------------------------------------------------

@njit(cache=True)
def _general_scratch(ents, n_ent):
    """Scratch for the walls' frames: (points, row) sized only when a tilted or polygon wall is
    there (upright walls need none)."""
    for k in range(n_ent):
        if ents[k, E_GENERAL] != 0.0:
            return np.empty((N_POINTS, 3)), np.empty(N_ECOLS)
    return np.empty((0, 3)), np.empty(0)


@njit(cache=True)
def _to_local(pts, e, out, row):
    """The vehicle's points in wall ``e``'s frame (``xi`` along the normal, then the opening's
    axes u, v; the centre at 0) into ``out``, ``e`` with its centre at 0 into ``row``; returns
    ``|xi|`` of the vehicle's centre (the mean of the body corners)."""
    for c in range(N_ECOLS):
        row[c] = e[c]
    row[E_X] = row[E_Y] = row[E_Z] = 0.0
    for i in range(N_POINTS):
        dx, dy, dz = pts[i, 0] - e[E_X], pts[i, 1] - e[E_Y], pts[i, 2] - e[E_Z]
        for c in range(3):
            f = E_FRAME + 3 * c
            out[i, c] = e[f] * dx + e[f + 1] * dy + e[f + 2] * dz
    xi = 0.0
    for i in range(8):
        xi += out[i, 0]
    return abs(xi / 8.0) - 1e-9


@njit(cache=True)
def _general_clearance(local, prop, row, cut, geo):
    """The vehicle (points in the wall's frame) against a tilted or polygon wall (``row``, its
    centre at 0): cylinders and rectangles by :func:`_wall_clearance` in that frame (distances
    are rotation-invariant), polygons by :func:`_polygon_clearance`."""
    if row[E_TYPE] == POLYGON:
        return _polygon_clearance(local, prop, row, cut, geo)
    return _wall_clearance(local, prop, row, cut, geo)


@njit(cache=True)
def polygon_beta(y, z, e):
    """Signed in-plane distance to a polygon opening's rim (positive inside), local frame."""
    nv = int(e[E_NV])
    return polygon_margin(y, z, e[E_VY:E_VY + nv], e[E_VZ:E_VZ + nv], nv)


@njit(cache=True)
def _poly_point(x, y, z, e):
    return _combine(abs(x) - 0.5 * e[E_T], polygon_beta(y, z, e))


@njit(cache=True)
def _poly_outside(ax, ay, az, bx, by, bz, xf, e):
    """Exact least distance to the solid of a segment on one side of the slab (``xf`` the near
    face). Where the point projects into the opening the distance is the one to the rim edges
    drawn on that face (3-D segment distances), elsewhere the distance to the face, linear along
    the segment: so the least is over the rim edges and the ends that project outside."""
    nv = int(e[E_NV])
    best = np.inf
    for j in range(nv):
        i = j + 1 if j + 1 < nv else 0
        best = min(best, segment_distance_3d(ax, ay, az, bx, by, bz, xf, e[E_VY + j],
                                             e[E_VZ + j], xf, e[E_VY + i], e[E_VZ + i]))
    vy, vz = e[E_VY:E_VY + nv], e[E_VZ:E_VZ + nv]
    if not point_in_polygon(ay, az, vy, vz, nv):
        best = min(best, abs(ax - xf))
    if not point_in_polygon(by, bz, vy, vz, nv):
        best = min(best, abs(bx - xf))
    return best


@njit(cache=True)
def _poly_inside(ax, ay, az, bx, by, bz, e):
    """The least signed distance of a segment inside the slab. With the projection inside the
    opening it is the least distance to the rim (exact, 2-D segment distances). A part outside
    the opening is in the solid: then the value is negative, the deepest of the checked points
    (the ends, the crossings' midpoints and quarter points, the slab's mid-plane), at most the
    depth of the deepest point."""
    nv = int(e[E_NV])
    vy, vz = e[E_VY:E_VY + nv], e[E_VZ:E_VZ + nv]
    rim = np.inf
    for j in range(nv):
        i = j + 1 if j + 1 < nv else 0
        rim = min(rim, segment_distance_2d(ay, az, by, bz, vy[j], vz[j], vy[i], vz[i]))
    cross = np.empty(2 * MAX_VERTICES + 3)
    m = segment_crossings(ay, az, by, bz, vy, vz, nv, cross[1:])
    if m == 0 and point_in_polygon(ay, az, vy, vz, nv) and point_in_polygon(by, bz, vy, vz, nv):
        return rim
    cross[0] = 0.0
    cross[m + 1] = 1.0
    n = m + 2
    dx = bx - ax
    if dx != 0.0:
        sk = -ax / dx
        if 0.0 < sk < 1.0:
            cross[n] = sk
            n += 1
    brk = np.sort(cross[:n])
    neg = np.inf
    for q in range(n):
        s = brk[q]
        neg = min(neg, _poly_point(ax + s * dx, ay + s * (by - ay), az + s * (bz - az), e))
        if q + 1 < n:
            for w in (0.25, 0.5, 0.75):
                s = brk[q] + w * (brk[q + 1] - brk[q])
                neg = min(neg, _poly_point(ax + s * dx, ay + s * (by - ay), az + s * (bz - az),
                                           e))
    return neg if neg < 0.0 else rim


@njit(cache=True)
def _poly_segment(ax, ay, az, bx, by, bz, e):
    """Least signed distance of a segment (local frame) to a polygon wall's solid: exact when
    apart (the parts in front of, inside and behind the slab, :func:`_poly_outside`,
    :func:`_poly_inside`), negative exactly when some point is inside the solid."""
    h = 0.5 * e[E_T]
    best = min(_poly_point(ax, ay, az, e), _poly_point(bx, by, bz, e))
    dx = bx - ax
    if dx == 0.0:
        if abs(ax) <= h:
            return min(best, _poly_inside(ax, ay, az, bx, by, bz, e))
        return min(best, _poly_outside(ax, ay, az, bx, by, bz, math.copysign(h, ax), e))
    sf, sb = (-h - ax) / dx, (h - ax) / dx
    s_in, s_out = min(sf, sb), max(sf, sb)
    dy, dz = by - ay, bz - az
    lo, hi = max(s_in, 0.0), min(s_out, 1.0)
    if lo <= hi:
        best = min(best, _poly_inside(ax + lo * dx, ay + lo * dy, az + lo * dz, ax + hi * dx,
                                      ay + hi * dy, az + hi * dz, e))
    if s_in > 0.0:
        s1 = min(s_in, 1.0)
        best = min(best, _poly_outside(ax, ay, az, ax + s1 * dx, ay + s1 * dy, az + s1 * dz,
                                       -h if dx > 0.0 else h, e))
    if s_out < 1.0:
        s0 = max(s_out, 0.0)
        best = min(best, _poly_outside(ax + s0 * dx, ay + s0 * dy, az + s0 * dz, bx, by, bz,
                                       h if dx > 0.0 else -h, e))
    return best


@njit(cache=True)
def _poly_bounds(ax, ay, az, bx, by, bz, e):
    """Lower bounds ``(alpha, beta)`` over a segment (local frame): the least ``|xi| - t/2``
    (convex along it) and the least rim margin, from the middle's margin minus half the
    projection's length (the margin is 1-Lipschitz)."""
    h = 0.5 * e[E_T]
    amin = -h if ax * bx <= 0.0 else min(abs(ax), abs(bx)) - h
    half = 0.5 * math.sqrt((by - ay) ** 2 + (bz - az) ** 2)
    return amin, polygon_beta(0.5 * (ay + by), 0.5 * (az + bz), e) - half


@njit(cache=True)
def _box_frame(local, bc, ax):
    """Centre (3) and half-axis vectors (3 x 3, rows) of the body box from its 8 corners."""
    for c in range(3):
        bc[c] = 0.0
        for i in range(8):
            bc[c] += local[i, c]
        bc[c] /= 8.0
        ax[0, c] = 0.5 * (local[1, c] - local[0, c])       # bit 0, 1, 2: the box's three edges
        ax[1, c] = 0.5 * (local[2, c] - local[0, c])
        ax[2, c] = 0.5 * (local[4, c] - local[0, c])


@njit(cache=True)
def _box_coords(x, y, z, bc, ax, out):
    """Coordinates of a point along the box's half axes, in units of the half sizes."""
    for k in range(3):
        hk2 = ax[k, 0] ** 2 + ax[k, 1] ** 2 + ax[k, 2] ** 2
        out[k] = ((x - bc[0]) * ax[k, 0] + (y - bc[1]) * ax[k, 1] + (z - bc[2]) * ax[k, 2]) / hk2


@njit(cache=True)
def _point_box(x, y, z, bc, ax, hs, cb):
    """Signed distance of a point to the solid box (negative inside)."""
    _box_coords(x, y, z, bc, ax, cb)
    inside = -np.inf
    out2 = 0.0
    for k in range(3):
        o = (abs(cb[k]) - 1.0) * hs[k]
        if o > 0.0:
            out2 += o * o
        inside = max(inside, o)
    return math.sqrt(out2) if out2 > 0.0 else inside


@njit(cache=True)
def _segment_in_box_depth(x0, y0, z0, x1, y1, z1, bc, ax, hs, c0, c1):
    """Minus the depth of the deepest point of a segment inside the solid box, or ``inf`` when
    the segment misses the box (the clip of the segment to the box, then a ternary search of the
    concave depth along the clip)."""
    _box_coords(x0, y0, z0, bc, ax, c0)
    _box_coords(x1, y1, z1, bc, ax, c1)
    lo, hi = 0.0, 1.0
    for k in range(3):
        d = c1[k] - c0[k]
        if d == 0.0:
            if abs(c0[k]) > 1.0:
                return np.inf
            continue
        ta, tb = (-1.0 - c0[k]) / d, (1.0 - c0[k]) / d
        lo, hi = max(lo, min(ta, tb)), min(hi, max(ta, tb))
        if lo > hi:
            return np.inf
    best = 0.0
    a, b = lo, hi
    for _ in range(40):
        m1, m2 = a + (b - a) / 3.0, b - (b - a) / 3.0
        d1 = d2 = np.inf
        for k in range(3):
            d1 = min(d1, (1.0 - abs(c0[k] + m1 * (c1[k] - c0[k]))) * hs[k])
            d2 = min(d2, (1.0 - abs(c0[k] + m2 * (c1[k] - c0[k]))) * hs[k])
        best = max(best, d1, d2)
        if d1 < d2:
            a = m1
        else:
            b = m2
    return -best


@njit(cache=True)
def _skeleton_clearance(local, e, cut):
    """The solid body box against a polygon wall's edges: the rim's corners on both faces, the
    rim edges on both faces and the columns through the slab at each vertex. With a non-convex
    opening the solid can reach into the box between its edges; when apart, the box's distance is
    the least of its edges' (:func:`_poly_segment`) and these corners' (docs/model.md,
    section 7.1). Returns at least ``cut`` when nothing is nearer."""
    nv = int(e[E_NV])
    h = 0.5 * e[E_T]
    bc = np.empty(3)
    ax = np.empty((3, 3))
    hs = np.empty(3)
    cb = np.empty(3)
    c1 = np.empty(3)
    _box_frame(local, bc, ax)
    rad = 0.0
    for k in range(3):
        hs[k] = math.sqrt(ax[k, 0] ** 2 + ax[k, 1] ** 2 + ax[k, 2] ** 2)
        rad += hs[k] * hs[k]
    rad = math.sqrt(rad)
    best = cut
    gap_x = max(abs(bc[0]) - h, 0.0)
    for j in range(nv):
        i = j + 1 if j + 1 < nv else 0
        yj, zj, yi, zi = e[E_VY + j], e[E_VZ + j], e[E_VY + i], e[E_VZ + i]
        near = math.sqrt(gap_x * gap_x + (bc[1] - yj) ** 2 + (bc[2] - zj) ** 2) - rad
        if near < best:
            for xf in (-h, h):
                best = min(best, _point_box(xf, yj, zj, bc, ax, hs, cb))
            best = min(best, _segment_in_box_depth(-h, yj, zj, h, yj, zj, bc, ax, hs, cb, c1))
        edge = segment_distance_2d(bc[1], bc[2], bc[1], bc[2], yj, zj, yi, zi)
        if math.sqrt(gap_x * gap_x + edge * edge) - rad < best:
            for xf in (-h, h):
                best = min(best, _segment_in_box_depth(xf, yj, zj, xf, yi, zi, bc, ax, hs, cb,
                                                       c1))
    return best


@njit(cache=True)
def _polygon_clearance(local, prop, e, cut, geo):
    """Signed distance of the vehicle (points in the wall's frame) to a polygon wall's solid, or
    a value of at least ``cut`` when nothing comes below it: the 16 segments and capsules
    (:func:`_poly_segment`, pruned by :func:`_poly_bounds`) and the box's skeleton term."""
    best = cut
    for m in range(N_SEGMENTS):
        r = prop if m >= N_BOX_EDGES else 0.0
        ia, ib = SEGMENTS[m, 0], SEGMENTS[m, 1]
        ax_, ay, az = local[ia, 0], local[ia, 1], local[ia, 2]
        bx, by, bz = local[ib, 0], local[ib, 1], local[ib, 2]
        amin, bmin = _poly_bounds(ax_, ay, az, bx, by, bz, e)
        cap = best + r
        lb = _combine(amin, bmin) if amin > 0.0 or bmin > 0.0 else -np.inf
        if lb >= cap:
            continue
        best = min(best, _poly_segment(ax_, ay, az, bx, by, bz, e) - r)
    return min(best, _skeleton_clearance(local, e, best))


@njit(cache=True)
def _hold_time(a, b, va, vb, c):
    """How long ``sqrt(max(a - va t, 0)^2 + max(b - vb t, 0)^2) >= c`` holds (``c >= 0``)."""
    ap, bp = max(a, 0.0), max(b, 0.0)
    if ap * ap + bp * bp < c * c or (a <= 0.0 and b <= 0.0):
        return 0.0
    ta = a / va if a > 0.0 and va > 0.0 else (np.inf if a > 0.0 else 0.0)
    tb = b / vb if b > 0.0 and vb > 0.0 else (np.inf if b > 0.0 else 0.0)
    if ta > 0.0 and tb > 0.0:             # both terms shrink until the first reaches zero
        first = min(ta, tb)
        qa = va * va + vb * vb
        qb = a * va + b * vb
        qc = a * a + b * b - c * c        # >= 0 here: f(0) >= c
        if qa > 0.0:
            disc = qb * qb - qa * qc
            if disc >= 0.0:
                t = (qb - math.sqrt(disc)) / qa
                if t <= first:
                    return max(t, 0.0)
    # one term left
    if ta >= tb:
        return np.inf if va <= 0.0 else max((a - c) / va, 0.0)
    return np.inf if vb <= 0.0 else max((b - c) / vb, 0.0)


@njit(cache=True)
def _hold(pts, prop, ents, n_ent, cx, reach, geo, vx, vyz, c, speed):
    """How long the clearance certainly stays at least ``c >= 0`` when no vehicle point moves
    faster than ``vx`` along x, ``vyz`` across and ``speed`` in any direction.

    Outside the solid the signed distance is ``sqrt(alpha^2 + beta^2)`` of the positive parts, and
    a segment's least ``alpha`` (convex along it) and least ``beta`` (concave: at an end) change no
    faster than ``vx`` and ``vyz``; a wall beyond the vehicle's reach is at least its x gap away.
    A tilted or polygon wall in its own frame, with ``speed`` for both rates; a polygon's least
    ``beta`` from :func:`_poly_bounds` (it need not be concave), and the box's skeleton term
    changes no faster than ``speed``.
    """
    hold = np.inf
    local, row = _general_scratch(ents, n_ent)
    for k in range(n_ent):
        e = ents[k]
        h = 0.5 * e[E_T]
        general = e[E_GENERAL] != 0.0
        if general:
            gap = _to_local(pts, e, local, row) - h - reach
            q, e, vn, vt, xc = local, row, speed, speed, 0.0
        else:
            xc = e[E_X]
            gap = max(abs(cx - xc) - h, 0.0) - reach
            q, vn, vt = pts, vx, vyz
        if gap > c:
            hold = min(hold, (gap - c) / vn if vn > 0.0 else np.inf)
            continue
        poly = general and e[E_TYPE] == POLYGON
        if not poly:
            for i in range(N_POINTS):
                geo[i, 0] = abs(q[i, 0] - xc) - h
                geo[i, 1] = opening_margin(q[i, 1], q[i, 2], e)
        for m in range(N_SEGMENTS):
            r = prop if m >= N_BOX_EDGES else 0.0
            ia = SEGMENTS[m, 0]
            ib = SEGMENTS[m, 1]
            if poly:
                amin, bmin = _poly_bounds(q[ia, 0], q[ia, 1], q[ia, 2], q[ib, 0], q[ib, 1],
                                          q[ib, 2], e)
            else:
                amin = -h if (q[ia, 0] - xc) * (q[ib, 0] - xc) <= 0.0 else \
                    min(geo[ia, 0], geo[ib, 0])
                bmin = min(geo[ia, 1], geo[ib, 1])
            hold = min(hold, _hold_time(amin, bmin, vn, vt, c + r))
            if hold <= 0.0:
                return 0.0
        if poly:
            sk = _skeleton_clearance(q, e, np.inf)
            hold = min(hold, (sk - c) / speed if speed > 0.0 else np.inf)
            if hold <= 0.0:
                return 0.0
    return hold


@njit(cache=True)
def _path_near(s0, s1, dt, e, reach):
    """Whether the centre's path (in the hull of the Hermite curve's Bezier control points) comes
    within ``reach`` of a tilted wall's slab, along its normal."""
    lo, hi = np.inf, -np.inf
    for j in range(4):
        xi = 0.0
        for c in range(3):
            if j == 0:
                q = s0[S_POS + c]
            elif j == 1:
                q = s0[S_POS + c] + dt * s0[S_VEL + c] / 3.0
            elif j == 2:
                q = s1[S_POS + c] - dt * s1[S_VEL + c] / 3.0
            else:
                q = s1[S_POS + c]
            xi += e[E_FRAME + c] * (q - e[E_X + c])
        lo, hi = min(lo, xi), max(hi, xi)
    half = 0.5 * e[E_T]
    return hi + reach >= -half and lo - reach <= half


@njit(cache=True)
def _lowest_z(pts, prop):
    z = np.inf
    for i in range(N_POINTS):
        z = min(z, pts[i, 2] - (prop if i >= ARM_POINT0 else 0.0))
    return z


@njit(cache=True)
def _widths(pts, prop, out):
    # rotations keep distances: the tips' world distance is the paper's r_front / r_rear
    t1, t2, t3, t4 = ARM_POINT0 + 4, ARM_POINT0 + 5, ARM_POINT0 + 6, ARM_POINT0 + 7
    f = 0.0
    r = 0.0
    for c in range(3):
        f += (pts[t1, c] - pts[t4, c]) ** 2
        r += (pts[t2, c] - pts[t3, c]) ** 2
    out[3] = math.sqrt(f) + 2.0 * prop
    out[4] = math.sqrt(r) + 2.0 * prop


@njit(cache=True)
def pose_check(s, p, ents, n_ent, pts, geo, out):
    """One pose (state ``s``, 12-vector) on its own: ``out`` as :func:`sweep_clearance`'s;
    ``pts`` and ``geo`` (16 x 3) are scratch."""
    prop = p[P_PROP]
    vehicle_points(s[S_POS], s[S_POS + 1], s[S_POS + 2], s[S_ATT], s[S_ATT + 1],
                   s[S_ARMS:S_ARMS + 4], p, pts)
    out[0] = pose_clearance(pts, prop, ents, n_ent, s[S_POS], max_reach(p), geo)
    out[1] = _lowest_z(pts, prop)
    out[2] = 1.0
    _widths(pts, prop, out)


@njit(cache=True)
def _lag_weight(t, tau, den):
    # share of the step's attitude change done at time t on the first-order lag's exponential
    return math.expm1(-t / tau) / den


@njit(cache=True)
def motion_bound(s0, s1, tgt, dt, p, servo_rate):
    """Upper bounds (m/s) on the speed of every point of the vehicle's segments along the
    sweep's path from ``s0`` to ``s1`` (servo targets ``tgt``): ``(speed, along x, across x)``.

    Centre: the Hermite curve's velocity is a quadratic Bezier curve with control points
    ``v0``, ``3 (p1 - p0) / dt - v0 - v1``, ``v1``, so it stays in their convex hull (per
    component too). Attitude: the lag's rate is largest at the start;
    ``|omega| = sqrt(phi'^2 + theta'^2)`` for ``R = Ry(theta) Rx(phi)``, times the largest
    distance of a segment point from the centre. Servos: an arm point turns about its root at
    most ``servo_rate`` times the arm length.
    """
    v0 = 0.0
    v1 = 0.0
    vm = 0.0
    x0 = abs(s0[S_VEL])
    x1 = abs(s1[S_VEL])
    xm = 0.0
    for c in range(3):
        a = s0[S_VEL + c]
        b = s1[S_VEL + c]
        m = 3.0 * (s1[S_POS + c] - s0[S_POS + c]) / dt - a - b
        if c == 0:
            xm = abs(m)
        else:
            v0 += a * a
            v1 += b * b
            vm += m * m
    vx = max(x0, x1, xm)
    vyz = math.sqrt(max(v0, v1, vm))
    vc = math.sqrt(max(x0 * x0 + v0, x1 * x1 + v1, xm * xm + vm))
    w2 = 0.0
    for c, tau in ((0, p[P_TAU_R]), (1, p[P_TAU_P])):
        rate = abs(s1[S_ATT + c] - s0[S_ATT + c]) / (tau * -math.expm1(-dt / tau))
        w2 += rate * rate
    w, l, h, a = p[P_W], p[P_L], p[P_H], p[P_ARM]
    reach = max(math.sqrt(w * w + l * l + h * h), math.sqrt(w * w + l * l) + a)
    turn = math.sqrt(w2) * reach
    for m in range(4):
        if tgt[m] != s0[S_ARMS + m]:
            turn += servo_rate * a
            break
    return vc + turn, vx + turn, vyz + turn


@njit(cache=True)
def _pose_at(t, s0, s1, tgt, dt, p, servo_rate, den_r, den_p, arms, pts):
    """The vehicle's points at time ``t`` of the step; returns the centre's x."""
    s = t / dt
    s2, s3 = s * s, s * s * s
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    cx = h00 * s0[S_POS] + h10 * dt * s0[S_VEL] + h01 * s1[S_POS] + h11 * dt * s1[S_VEL]
    cy = (h00 * s0[S_POS + 1] + h10 * dt * s0[S_VEL + 1] + h01 * s1[S_POS + 1]
          + h11 * dt * s1[S_VEL + 1])
    cz = (h00 * s0[S_POS + 2] + h10 * dt * s0[S_VEL + 2] + h01 * s1[S_POS + 2]
          + h11 * dt * s1[S_VEL + 2])
    phi = s0[S_ATT] + (s1[S_ATT] - s0[S_ATT]) * _lag_weight(t, p[P_TAU_R], den_r)
    theta = s0[S_ATT + 1] + (s1[S_ATT + 1] - s0[S_ATT + 1]) * _lag_weight(t, p[P_TAU_P], den_p)
    move = servo_rate * t
    for m in range(4):
        a0 = s0[S_ARMS + m]
        gap = tgt[m] - a0
        arms[m] = a0 + (min(move, gap) if gap >= 0.0 else max(-move, gap))
    vehicle_points(cx, cy, cz, phi, theta, arms, p, pts)
    return cx


@njit(cache=True)
def _accuracy_floor(d):
    """The clearance ``c`` a check at clearance ``d >= 0`` guarantees until the next: >= 0
    (safety), and within ACCURACY_ABS + ACCURACY_REL * d of ``d`` up to ACCURACY_RANGE
    (accuracy)."""
    return max(0.0, min(d - ACCURACY_ABS - ACCURACY_REL * d, ACCURACY_RANGE))


@njit(cache=True)
def _closest(d, t, t_new, best, t_lo, t_best, t_hi):
    """The closest checked pose and its neighbours in time, after a check at ``t_new``
    (clearance ``d``; the previous check at ``t``): ``(best, t_lo, t_best, t_hi)``, ``t_hi < 0``
    until a check after the closest one."""
    if d < best:
        return d, t, t_new, -1.0
    if t_hi < 0.0:
        return best, t_lo, t_best, t_new
    return best, t_lo, t_best, t_hi


@njit(cache=True)
def _golden_next(a, m, b):
    """The next golden-section probe in the bracket ``a < m < b``, in its larger part."""
    return m - _GOLD * (m - a) if m - a > b - m else m + _GOLD * (b - m)


@njit(cache=True)
def _golden_keep(x, f, a, m, b, best):
    """The bracket ``(a, m, b)`` and its least value after a probe at ``x`` of value ``f``."""
    if f < best:
        if x < m:
            b = m
        else:
            a = m
        return a, x, b, f
    if x < m:
        return x, m, b, best
    return a, m, x, best


@njit(cache=True)
def sweep_clearance(s0, s1, tgt, dt, p, ents, n_ent, servo_rate, tol, pts0, pts1, geo, out):
    """Check the motion from state ``s0`` to ``s1`` (12-vectors, :data:`morph_gym.layout.STATE`)
    over one control period ``dt``, the servos slewing at ``servo_rate`` towards ``tgt``.

    ``pts0``/``pts1``/``geo`` are scratch (16 x 3); ``pts1`` holds the end pose's points on return.
    Writes ``out = [clearance, lowest point z, poses checked, r_front, r_rear]``: the smallest
    exact clearance over the poses checked (the end pose; near a wall also the start pose, the
    conservative-advancement poses and :data:`REFINE_PROBES` probes around the closest one), the
    lowest point over them, and the widths at the end pose (propellers included).
    """
    prop = p[P_PROP]
    reach = max_reach(p)
    vehicle_points(s1[S_POS], s1[S_POS + 1], s1[S_POS + 2], s1[S_ATT], s1[S_ATT + 1],
                   s1[S_ARMS:S_ARMS + 4], p, pts1)
    _widths(pts1, prop, out)
    # the centre's x stays in the hull of the Hermite curve's Bezier control points
    xa, xb = s0[S_POS], s1[S_POS]
    xm, xn = xa + dt * s0[S_VEL] / 3.0, xb - dt * s1[S_VEL] / 3.0
    far = reach + ACCURACY_RANGE
    xlo = min(min(xa, xb), min(xm, xn)) - far
    xhi = max(max(xa, xb), max(xm, xn)) + far
    near = False
    for k in range(n_ent):
        half = 0.5 * ents[k, E_T]
        if ents[k, E_GENERAL] != 0.0:
            near = near or _path_near(s0, s1, dt, ents[k], far)
        elif ents[k, E_X] + half >= xlo and ents[k, E_X] - half <= xhi:
            near = True
    if not near:
        # every point stays ACCURACY_RANGE or more from every wall all step: the end pose's
        # clearance is reported, and the true minimum is certainly above the accuracy bound
        out[0] = pose_clearance(pts1, prop, ents, n_ent, s1[S_POS], reach, geo)
        out[1] = _lowest_z(pts1, prop)
        out[2] = 1.0
        return
    speed, vx, vyz = motion_bound(s0, s1, tgt, dt, p, servo_rate)
    den_r = math.expm1(-dt / p[P_TAU_R])
    den_p = math.expm1(-dt / p[P_TAU_P])
    arms = np.empty(4)
    cx = _pose_at(0.0, s0, s1, tgt, dt, p, servo_rate, den_r, den_p, arms, pts0)
    d = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
    best = d
    low = _lowest_z(pts0, prop)
    n = 1
    t = 0.0
    t_lo, t_best, t_hi = 0.0, 0.0, -1.0  # the closest checked pose and its neighbours
    while t < dt:
        if speed > 0.0:
            # until the next check the clearance certainly stays at least c: >= 0 (safety), and
            # within ACCURACY_ABS + ACCURACY_REL * d of this pose's up to ACCURACY_RANGE
            # (accuracy); at least tol / speed, so that a contact missed in between is shallower
            # than tol / 2
            if d >= 0.0:
                c = _accuracy_floor(d)
                step = max(d - c, tol) / speed
                if t + step < dt:
                    step = max(step, _hold(pts0, prop, ents, n_ent, cx, reach, geo, vx, vyz,
                                           c, speed))
            else:                         # in contact: the step already counts as a collision
                step = max(-d, CONTACT_STEP) / speed
            t_new = t + step
        else:
            t_new = dt
        if t_new >= dt:
            t_new = dt
            d = pose_clearance(pts1, prop, ents, n_ent, s1[S_POS], reach, geo)
            low = min(low, _lowest_z(pts1, prop))
        else:
            cx = _pose_at(t_new, s0, s1, tgt, dt, p, servo_rate, den_r, den_p, arms, pts0)
            d = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
            low = min(low, _lowest_z(pts0, prop))
        n += 1
        best, t_lo, t_best, t_hi = _closest(d, t, t_new, best, t_lo, t_best, t_hi)
        t = t_new
    if t_hi < 0.0:
        t_hi = t_best
    # golden-section refinement of the minimum on [t_lo, t_hi] around t_best
    a, m, b = t_lo, t_best, t_hi
    for _ in range(REFINE_PROBES if best < ACCURACY_RANGE else 0):
        if b - a <= 1e-9 * dt:
            break
        x = _golden_next(a, m, b)
        cx = _pose_at(x, s0, s1, tgt, dt, p, servo_rate, den_r, den_p, arms, pts0)
        f = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
        low = min(low, _lowest_z(pts0, prop))
        n += 1
        a, m, b, best = _golden_keep(x, f, a, m, b, best)
    out[0] = best
    out[1] = low
    out[2] = float(n)


def vehicle_clearance(position, phi, theta, arms, vehicle_vec: np.ndarray, ents: np.ndarray
                      ) -> float:
    """Signed clearance (m) of one pose against packed entrances; a convenience for tests/tools."""
    pts = np.empty((N_POINTS, 3))
    arms = np.asarray(arms, dtype=float)
    vehicle_points(float(position[0]), float(position[1]), float(position[2]), float(phi),
                   float(theta), arms, vehicle_vec, pts)
    ents = np.ascontiguousarray(np.atleast_2d(ents), dtype=float)
    return float(pose_clearance(pts, vehicle_vec[P_PROP], ents, len(ents), float(position[0]),
                                vehicle_reach(arms, vehicle_vec), np.empty((N_POINTS, 3))))


# A path pose's position and velocity sit where a state's do, so _path_near reads either.
assert (PO_POS, PO_VEL) == (S_POS, S_VEL)


@njit(cache=True)
def _path_pose(t, path, h, p, arms, pts):
    """The vehicle's points at time ``t`` of a sampled path (rows of
    :data:`morph_gym.layout.POSE`, ``h`` apart): between two rows the box's centre on the cubic
    Hermite curve of their positions and velocities, the attitude on the slerp of their
    quaternions, the servo angles linear. Returns the centre's x."""
    n = path.shape[0] - 1
    j = min(int(t / h), n - 1)
    s = min(max(t / h - j, 0.0), 1.0)
    a, b = path[j], path[j + 1]
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    c = np.empty(3)
    for k in range(3):
        c[k] = (h00 * a[PO_POS + k] + h10 * h * a[PO_VEL + k] + h01 * b[PO_POS + k]
                + h11 * h * b[PO_VEL + k])
    dot = 0.0
    for k in range(4):
        dot += a[PO_QUAT + k] * b[PO_QUAT + k]
    sign = 1.0 if dot >= 0.0 else -1.0
    dot = abs(dot)
    if dot > 1.0 - 1e-12:
        wa, wb = 1.0 - s, sign * s
    else:
        om = math.acos(dot)
        so = math.sin(om)
        wa, wb = math.sin((1.0 - s) * om) / so, sign * math.sin(s * om) / so
    q = np.empty(4)
    nq = 0.0
    for k in range(4):
        q[k] = wa * a[PO_QUAT + k] + wb * b[PO_QUAT + k]
        nq += q[k] * q[k]
    nq = math.sqrt(nq)
    r = quat_matrix(q[0] / nq, q[1] / nq, q[2] / nq, q[3] / nq)
    for m in range(4):
        arms[m] = a[PO_ARMS + m] + s * (b[PO_ARMS + m] - a[PO_ARMS + m])
    rotated_points(c[0], c[1], c[2], r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], arms,
                   p, pts)
    return c[0]


@njit(cache=True)
def path_speed(path, h, p):
    """An upper bound (m/s) on the speed of every vehicle point along :func:`_path_pose`'s
    path: per piece, the centre's Hermite velocity (in the hull of its quadratic Bezier control
    points), plus the slerp's constant turn rate times the vehicle's reach, plus the servo
    angles' rate times the arm length."""
    reach = max_reach(p)
    best = 0.0
    for j in range(path.shape[0] - 1):
        a, b = path[j], path[j + 1]
        v0 = v1 = vm = 0.0
        for k in range(3):
            m = 3.0 * (b[PO_POS + k] - a[PO_POS + k]) / h - a[PO_VEL + k] - b[PO_VEL + k]
            v0 += a[PO_VEL + k] ** 2
            v1 += b[PO_VEL + k] ** 2
            vm += m * m
        dot = 0.0
        for k in range(4):
            dot += a[PO_QUAT + k] * b[PO_QUAT + k]
        turn = (2.0 * math.acos(min(abs(dot), 1.0)) + 1e-6) / h
        rate = 0.0
        for m in range(4):
            rate = max(rate, abs(b[PO_ARMS + m] - a[PO_ARMS + m]) / h)
        best = max(best, math.sqrt(max(v0, v1, vm)) + turn * reach + rate * p[P_ARM])
    return best


@njit(cache=True)
def sweep_path(path, dt, p, ents, n_ent, tol, pts0, pts1, geo, out):
    """Check the motion along a sampled path over one control period ``dt`` (``path``: rows of
    :data:`morph_gym.layout.POSE` at equal times from the start to the end, the rigid-body
    model's substeps; :func:`_path_pose` between them). ``out`` as :func:`sweep_clearance`'s:
    near a wall, conservative advancement at :func:`path_speed` from the start (a contact missed
    between two checks is shallower than ``tol / 2``) and :data:`REFINE_PROBES` golden-section
    probes around the closest pose; the end pose always."""
    prop = p[P_PROP]
    reach = max_reach(p)
    n = path.shape[0] - 1
    h = dt / n
    arms = np.empty(4)
    cx = _path_pose(dt, path, h, p, arms, pts1)
    _widths(pts1, prop, out)
    far = reach + ACCURACY_RANGE          # as in sweep_clearance
    near = False
    for j in range(n):
        pa, pb = path[j], path[j + 1]
        xs = (pa[PO_POS], pb[PO_POS], pa[PO_POS] + h * pa[PO_VEL] / 3.0,
              pb[PO_POS] - h * pb[PO_VEL] / 3.0)
        xlo, xhi = min(xs) - far, max(xs) + far
        for k in range(n_ent):
            half = 0.5 * ents[k, E_T]
            if ents[k, E_GENERAL] != 0.0:
                near = near or _path_near(pa, pb, h, ents[k], far)
            elif ents[k, E_X] + half >= xlo and ents[k, E_X] - half <= xhi:
                near = True
    end = pose_clearance(pts1, prop, ents, n_ent, cx, reach, geo)
    if not near:
        out[0] = end
        out[1] = _lowest_z(pts1, prop)
        out[2] = 1.0
        return
    speed = path_speed(path, h, p)
    cx = _path_pose(0.0, path, h, p, arms, pts0)
    d = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
    best = d
    low = min(_lowest_z(pts0, prop), _lowest_z(pts1, prop))
    checks = 2
    t = 0.0
    t_lo, t_best, t_hi = 0.0, 0.0, -1.0
    while t < dt:
        if speed > 0.0:
            if d >= 0.0:
                t_new = t + max(d - _accuracy_floor(d), tol) / speed
            else:
                t_new = t + max(-d, CONTACT_STEP) / speed
        else:
            t_new = dt
        if t_new >= dt:
            t_new = dt
            d = end
        else:
            cx = _path_pose(t_new, path, h, p, arms, pts0)
            d = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
            low = min(low, _lowest_z(pts0, prop))
            checks += 1
        best, t_lo, t_best, t_hi = _closest(d, t, t_new, best, t_lo, t_best, t_hi)
        t = t_new
    if t_hi < 0.0:
        t_hi = t_best
    a, m, b = t_lo, t_best, t_hi
    for _ in range(REFINE_PROBES if best < ACCURACY_RANGE else 0):
        if b - a <= 1e-9 * dt:
            break
        x = _golden_next(a, m, b)
        cx = _path_pose(x, path, h, p, arms, pts0)
        f = pose_clearance(pts0, prop, ents, n_ent, cx, reach, geo)
        low = min(low, _lowest_z(pts0, prop))
        checks += 1
        a, m, b, best = _golden_keep(x, f, a, m, b, best)
    out[0] = best
    out[1] = low
    out[2] = float(checks)
