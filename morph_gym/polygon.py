"""Plane and segment geometry for polygon openings and tilted walls (docs/model.md, section 6.1).

Pure numpy/numba, shared by the schema checks (:mod:`morph_gym.entrances`), the collision check
(:mod:`morph_gym.collision`), the passability search (:mod:`morph_gym.passability`), the renderer
and the NMPC expert:

- :func:`wall_frame`: the wall's rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)``; its columns are the
  wall normal ``n`` and the opening's in-plane axes ``u`` (width) and ``v`` (height), so a point
  ``c + xi n + eta u + zeta v`` has local coordinates ``(xi, eta, zeta)``;
- points, segments and polygons in the plane: crossing-number inclusion, the signed distance to a
  polygon's boundary, exact segment-segment distances in 2-D and 3-D, simplicity checks;
- :func:`convex_cover`: convex pieces (as half-planes) whose union is the polygon and that may
  overlap: the polygon itself when convex, the maximal rectangles of a rectilinear polygon (exactly
  the maximal convex subsets bounded by its edges' lines), else the pieces of a Hertel-Mehlhorn
  convex partition.

Polygons are flat arrays ``(y0, z0, y1, z1, ...)`` with a vertex count, as in the packed entrance
row; ``vy``/``vz`` below are the vertex coordinates as two arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["wall_frame", "point_in_polygon", "polygon_margin", "segment_distance_2d",
           "segment_distance_3d", "segments_intersect", "segment_crossings", "polygon_problem",
           "opening_problem", "MIN_OPENING_AREA",
           "signed_area",
           "convex_cover", "MAX_PIECES", "MAX_HALFPLANES", "is_convex", "is_rectilinear"]

MAX_PIECES = 16        # convex pieces of a cover
MAX_HALFPLANES = 32    # half-planes (edges) of a piece (a circle is searched as a 32-gon)
_EPS = 1e-12


@njit(cache=True)
def wall_frame(yaw, pitch, roll, out):
    """``out`` (3 x 3) = ``Rz(yaw) Ry(pitch) Rx(roll)``: columns ``n``, ``u``, ``v`` (world)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    # Rz Ry: n = (cy cp, sy cp, -sp), u0 = (-sy, cy, 0), v0 = (cy sp, sy sp, cp); roll about n
    n0, n1, n2 = cy * cp, sy * cp, -sp
    a0, a1, a2 = -sy, cy, 0.0
    b0, b1, b2 = cy * sp, sy * sp, cp
    out[0, 0], out[1, 0], out[2, 0] = n0, n1, n2
    out[0, 1], out[1, 1], out[2, 1] = cr * a0 + sr * b0, cr * a1 + sr * b1, cr * a2 + sr * b2
    out[0, 2], out[1, 2], out[2, 2] = -sr * a0 + cr * b0, -sr * a1 + cr * b1, -sr * a2 + cr * b2


@njit(cache=True)
def point_in_polygon(y, z, vy, vz, n):
    """Whether ``(y, z)`` lies inside the polygon (crossing number; boundary points either way)."""
    inside = False
    j = n - 1
    for i in range(n):
        yi, zi, yj, zj = vy[i], vz[i], vy[j], vz[j]
        if (zi > z) != (zj > z):
            yc = yi + (z - zi) * (yj - yi) / (zj - zi)
            if y < yc:
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def _point_segment_dist2(py, pz, ay, az, by, bz):
    dy, dz = by - ay, bz - az
    den = dy * dy + dz * dz
    s = 0.0 if den <= 0.0 else min(max(((py - ay) * dy + (pz - az) * dz) / den, 0.0), 1.0)
    ey, ez = ay + s * dy - py, az + s * dz - pz
    return ey * ey + ez * ez


@njit(cache=True)
def polygon_margin(y, z, vy, vz, n):
    """Signed distance from ``(y, z)`` to the polygon's boundary, positive inside."""
    best = np.inf
    j = n - 1
    for i in range(n):
        best = min(best, _point_segment_dist2(y, z, vy[j], vz[j], vy[i], vz[i]))
        j = i
    d = math.sqrt(best)
    return d if point_in_polygon(y, z, vy, vz, n) else -d


@njit(cache=True)
def segment_distance_3d(p0, p1, p2, q0, q1, q2, r0, r1, r2, s0, s1, s2):
    """Exact distance between the 3-D segments ``P -> Q`` and ``R -> S`` (Ericson, "Real-Time
    Collision Detection", 5.1.9, with the degenerate cases)."""
    d10, d11, d12 = q0 - p0, q1 - p1, q2 - p2
    d20, d21, d22 = s0 - r0, s1 - r1, s2 - r2
    w0, w1, w2 = p0 - r0, p1 - r1, p2 - r2
    a = d10 * d10 + d11 * d11 + d12 * d12
    e = d20 * d20 + d21 * d21 + d22 * d22
    f = d20 * w0 + d21 * w1 + d22 * w2
    if a <= _EPS and e <= _EPS:
        return math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if a <= _EPS:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d10 * w0 + d11 * w1 + d12 * w2
        if e <= _EPS:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d10 * d20 + d11 * d21 + d12 * d22
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > _EPS * a * e else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    x0 = p0 + s * d10 - r0 - t * d20
    x1 = p1 + s * d11 - r1 - t * d21
    x2 = p2 + s * d12 - r2 - t * d22
    return math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(cache=True)
def segment_distance_2d(ay, az, by, bz, cy, cz, dy, dz):
    """Exact distance between the 2-D segments ``A -> B`` and ``C -> D``."""
    if segments_intersect(ay, az, by, bz, cy, cz, dy, dz):
        return 0.0
    return math.sqrt(min(_point_segment_dist2(ay, az, cy, cz, dy, dz),
                         _point_segment_dist2(by, bz, cy, cz, dy, dz),
                         _point_segment_dist2(cy, cz, ay, az, by, bz),
                         _point_segment_dist2(dy, dz, ay, az, by, bz)))


@njit(cache=True)
def _orient(ay, az, by, bz, cy, cz):
    return (by - ay) * (cz - az) - (bz - az) * (cy - ay)


@njit(cache=True)
def _on_segment(ay, az, by, bz, py, pz):
    return (min(ay, by) - _EPS <= py <= max(ay, by) + _EPS
            and min(az, bz) - _EPS <= pz <= max(az, bz) + _EPS)


@njit(cache=True)
def segments_intersect(ay, az, by, bz, cy, cz, dy, dz):
    """Whether the closed 2-D segments ``A -> B`` and ``C -> D`` share a point."""
    o1 = _orient(ay, az, by, bz, cy, cz)
    o2 = _orient(ay, az, by, bz, dy, dz)
    o3 = _orient(cy, cz, dy, dz, ay, az)
    o4 = _orient(cy, cz, dy, dz, by, bz)
    if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and \
            ((o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)):
        return True
    if o1 == 0.0 and _on_segment(ay, az, by, bz, cy, cz):
        return True
    if o2 == 0.0 and _on_segment(ay, az, by, bz, dy, dz):
        return True
    if o3 == 0.0 and _on_segment(cy, cz, dy, dz, ay, az):
        return True
    if o4 == 0.0 and _on_segment(cy, cz, dy, dz, by, bz):
        return True
    return False


@njit(cache=True)
def segment_crossings(ay, az, by, bz, vy, vz, n, out):
    """Parameters ``s`` in (0, 1) where ``A -> B`` crosses or touches the polygon's edges, into
    ``out``; returns how many (sorted)."""
    m = 0
    dy, dz = by - ay, bz - az
    j = n - 1
    for i in range(n):
        ey, ez = vy[i] - vy[j], vz[i] - vz[j]
        den = dy * ez - dz * ey
        if den != 0.0:
            wy, wz = vy[j] - ay, vz[j] - az
            s = (wy * ez - wz * ey) / den
            r = (wy * dz - wz * dy) / den
            if 0.0 < s < 1.0 and -_EPS <= r <= 1.0 + _EPS and m < out.shape[0]:
                out[m] = s
                m += 1
        j = i
    out[:m] = np.sort(out[:m])
    return m


@njit(cache=True)
def signed_area(vy, vz, n):
    """Signed area (positive: counter-clockwise in the (y, z) plane)."""
    a = 0.0
    j = n - 1
    for i in range(n):
        a += vy[j] * vz[i] - vy[i] * vz[j]
        j = i
    return 0.5 * a


def polygon_problem(vy: np.ndarray, vz: np.ndarray) -> str | None:
    """Why the polygon is not simple (``None`` if it is): too few vertices, a repeated vertex,
    zero area, two edges that touch or cross, an edge folding back on its neighbour."""
    n = len(vy)
    if n < 3:
        return f"a polygon needs at least 3 vertices, got {n}"
    for i in range(n):
        j = (i + 1) % n
        if vy[i] == vy[j] and vz[i] == vz[j]:
            return f"vertices {i} and {j} coincide"
    scale = max(float(np.ptp(vy)), float(np.ptp(vz)), 1e-300)
    for i in range(n):
        a0, a1 = (vy[i], vz[i]), (vy[(i + 1) % n], vz[(i + 1) % n])
        for j in range(i + 1, n):
            b0, b1 = (vy[j], vz[j]), (vy[(j + 1) % n], vz[(j + 1) % n])
            adjacent = j == i + 1 or (i == 0 and j == n - 1)
            if adjacent:
                # neighbours share one vertex; a collinear fold-back shares more
                if i == 0 and j == n - 1:
                    p, q, r = b0, a0, a1          # edge j ends where edge i starts
                else:
                    p, q, r = a0, a1, b1
                cross = (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])
                dot = (q[0] - p[0]) * (r[0] - q[0]) + (q[1] - p[1]) * (r[1] - q[1])
                if abs(cross) <= 1e-14 * scale * scale and dot < 0.0:
                    return f"edges {i} and {j} fold back on each other"
                continue
            if segments_intersect(a0[0], a0[1], a1[0], a1[1], b0[0], b0[1], b1[0], b1[1]):
                return f"edges {i} and {j} intersect (the polygon is not simple)"
    if abs(signed_area(vy, vz, n)) <= 1e-12 * scale * scale:
        return "the polygon has zero area"
    return None


# The smallest opening a polygon may have (m^2): a smaller one is a typo or a unit error (no
# vehicle fits through a square millimetre), and its checks would work at rounding level.
MIN_OPENING_AREA = 1e-6


def opening_problem(vy: np.ndarray, vz: np.ndarray) -> str | None:
    """Why a simple polygon (vertices relative to the opening's centre) is not an opening
    (``None`` if it is): an area below :data:`MIN_OPENING_AREA`, or the centre (0, 0) not
    strictly inside the vertices' bounding box (the opening's size is read as twice the largest
    |y| and |z|, so a centre outside the box would report an opening far larger than it is).
    The centre may lie outside the polygon itself within that box: the random L, T and U
    openings are centred on their bounding box, whose centre can fall in a notch."""
    area = abs(signed_area(vy, vz, len(vy)))
    if area < MIN_OPENING_AREA:
        return f"the opening's area {area:.3g} m^2 is below {MIN_OPENING_AREA:g} m^2"
    if not (vy.min() < 0.0 < vy.max() and vz.min() < 0.0 < vz.max()):
        return (f"the centre (0, 0) is outside the vertices' bounding box y {vy.min():g} .. "
                f"{vy.max():g}, z {vz.min():g} .. {vz.max():g}: vertices are relative to the "
                "centre, which must lie inside the opening")
    return None


@njit(cache=True)
def is_convex(vy, vz, n):
    """Whether every turn of the polygon has the same sign (collinear vertices allowed)."""
    sign = 0.0
    for i in range(n):
        a, b, c = i, (i + 1) % n, (i + 2) % n
        o = _orient(vy[a], vz[a], vy[b], vz[b], vy[c], vz[c])
        if o != 0.0:
            if sign == 0.0:
                sign = o
            elif (o > 0.0) != (sign > 0.0):
                return False
    return True


@njit(cache=True)
def is_rectilinear(vy, vz, n):
    """Whether every edge is parallel to the y or the z axis."""
    for i in range(n):
        j = (i + 1) % n
        if vy[i] != vy[j] and vz[i] != vz[j]:
            return False
    return True


@njit(cache=True)
def _piece_from_polygon(py, pz, m, hp, k):
    """Half-planes ``a y + b z <= c`` (unit ``(a, b)``) of the convex polygon ``py, pz`` (m
    vertices, either orientation) into ``hp[k]``; returns the count."""
    ccw = signed_area(py, pz, m) > 0.0
    cnt = 0
    for i in range(m):
        j = (i + 1) % m
        ey, ez = py[j] - py[i], pz[j] - pz[i]
        ln = math.sqrt(ey * ey + ez * ez)
        if ln <= 0.0 or cnt >= hp.shape[1]:
            continue
        # outward normal: right of the edge for a counter-clockwise polygon
        a, b = (ez / ln, -ey / ln) if ccw else (-ez / ln, ey / ln)
        hp[k, cnt, 0], hp[k, cnt, 1] = a, b
        hp[k, cnt, 2] = a * py[i] + b * pz[i]
        cnt += 1
    return cnt


@njit(cache=True)
def _rect_cover(vy, vz, n, hp, nhp):
    """Maximal rectangles of a rectilinear polygon from the grid of its vertex coordinates."""
    ys = np.unique(vy[:n])
    zs = np.unique(vz[:n])
    ny, nz = ys.shape[0] - 1, zs.shape[0] - 1
    cell = np.zeros((ny, nz), dtype=np.bool_)
    for i in range(ny):
        for j in range(nz):
            cell[i, j] = point_in_polygon(0.5 * (ys[i] + ys[i + 1]), 0.5 * (zs[j] + zs[j + 1]),
                                          vy, vz, n)
    count = 0
    py = np.empty(4)
    pz = np.empty(4)
    for i0 in range(ny):
        for i1 in range(i0, ny):
            for j0 in range(nz):
                for j1 in range(j0, nz):
                    if not cell[i0:i1 + 1, j0:j1 + 1].all():
                        continue
                    # maximal: no side can grow by a row or column of inside cells
                    grow = (i0 > 0 and cell[i0 - 1, j0:j1 + 1].all()) or \
                        (i1 < ny - 1 and cell[i1 + 1, j0:j1 + 1].all()) or \
                        (j0 > 0 and cell[i0:i1 + 1, j0 - 1].all()) or \
                        (j1 < nz - 1 and cell[i0:i1 + 1, j1 + 1].all())
                    if grow or count >= hp.shape[0]:
                        continue
                    py[0], pz[0] = ys[i0], zs[j0]
                    py[1], pz[1] = ys[i1 + 1], zs[j0]
                    py[2], pz[2] = ys[i1 + 1], zs[j1 + 1]
                    py[3], pz[3] = ys[i0], zs[j1 + 1]
                    nhp[count] = _piece_from_polygon(py, pz, 4, hp, count)
                    count += 1
    return count


@njit(cache=True)
def _ear_triangles(vy, vz, n, tri):
    """Ear-clipping triangulation (vertex index triples into ``tri``); returns the count."""
    idx = np.arange(n)
    if signed_area(vy, vz, n) < 0.0:
        idx = idx[::-1].copy()
    m = n
    k = 0
    guard = 0
    while m > 3 and guard < 10 * n * n:
        guard += 1
        found = False
        for a in range(m):
            i0, i1, i2 = idx[(a - 1) % m], idx[a], idx[(a + 1) % m]
            if _orient(vy[i0], vz[i0], vy[i1], vz[i1], vy[i2], vz[i2]) <= 0.0:
                continue                       # reflex or flat: not an ear
            ear = True
            for b in range(m):
                q = idx[b]
                if q == i0 or q == i1 or q == i2:
                    continue
                if _orient(vy[i0], vz[i0], vy[i1], vz[i1], vy[q], vz[q]) >= 0.0 and \
                        _orient(vy[i1], vz[i1], vy[i2], vz[i2], vy[q], vz[q]) >= 0.0 and \
                        _orient(vy[i2], vz[i2], vy[i0], vz[i0], vy[q], vz[q]) >= 0.0:
                    ear = False
                    break
            if ear:
                tri[k, 0], tri[k, 1], tri[k, 2] = i0, i1, i2
                k += 1
                for b in range(a, m - 1):
                    idx[b] = idx[b + 1]
                m -= 1
                found = True
                break
        if not found:                          # only flat turns left: drop one
            for b in range(m):
                i0, i1, i2 = idx[(b - 1) % m], idx[b], idx[(b + 1) % m]
                if _orient(vy[i0], vz[i0], vy[i1], vz[i1], vy[i2], vz[i2]) == 0.0:
                    for c in range(b, m - 1):
                        idx[c] = idx[c + 1]
                    m -= 1
                    break
            else:
                break
    if m == 3:
        tri[k, 0], tri[k, 1], tri[k, 2] = idx[0], idx[1], idx[2]
        k += 1
    return k


@njit(cache=True)
def _hm_cover(vy, vz, n, hp, nhp):
    """Hertel-Mehlhorn: triangulate, then merge neighbouring pieces while the union stays convex."""
    tri = np.zeros((n, 3), dtype=np.int64)
    nt = _ear_triangles(vy, vz, n, tri)
    # pieces as counter-clockwise vertex index cycles
    cyc = -np.ones((nt, n), dtype=np.int64)
    ln = np.zeros(nt, dtype=np.int64)
    alive = np.ones(nt, dtype=np.bool_)
    for t in range(nt):
        cyc[t, :3] = tri[t]
        ln[t] = 3
    py = np.empty(n)
    pz = np.empty(n)
    merged = True
    while merged:
        merged = False
        for a in range(nt):
            if not alive[a]:
                continue
            for b in range(nt):
                if b == a or not alive[b]:
                    continue
                # a shared edge: (p, q) in a, (q, p) in b
                for i in range(ln[a]):
                    p, q = cyc[a, i], cyc[a, (i + 1) % ln[a]]
                    jb = -1
                    for j in range(ln[b]):
                        if cyc[b, j] == q and cyc[b, (j + 1) % ln[b]] == p:
                            jb = j
                    if jb < 0:
                        continue
                    # union cycle: a from q round to p, then b's vertices after p before q
                    m = 0
                    for s in range(ln[a]):
                        idx = cyc[a, (i + 1 + s) % ln[a]]
                        py[m], pz[m] = vy[idx], vz[idx]
                        m += 1
                    extra = ln[b] - 2
                    for s in range(extra):
                        idx = cyc[b, (jb + 2 + s) % ln[b]]
                        py[m], pz[m] = vy[idx], vz[idx]
                        m += 1
                    if m <= n and is_convex(py, pz, m):
                        newc = -np.ones(n, dtype=np.int64)
                        c = 0
                        for s in range(ln[a]):
                            newc[c] = cyc[a, (i + 1 + s) % ln[a]]
                            c += 1
                        for s in range(extra):
                            newc[c] = cyc[b, (jb + 2 + s) % ln[b]]
                            c += 1
                        cyc[a] = newc
                        ln[a] = c
                        alive[b] = False
                        merged = True
                        break
                if merged:
                    break
            if merged:
                break
    count = 0
    for a in range(nt):
        if alive[a] and count < hp.shape[0]:
            for s in range(ln[a]):
                py[s], pz[s] = vy[cyc[a, s]], vz[cyc[a, s]]
            nhp[count] = _piece_from_polygon(py, pz, ln[a], hp, count)
            count += 1
    return count


@njit(cache=True)
def convex_cover(vy, vz, n, hp, nhp):
    """Convex pieces covering the polygon: half-planes into ``hp`` (MAX_PIECES x MAX_HALFPLANES x
    3, ``a y + b z <= c``), their counts into ``nhp``; returns the number of pieces."""
    if is_convex(vy, vz, n):
        nhp[0] = _piece_from_polygon(vy[:n].copy(), vz[:n].copy(), n, hp, 0)
        return 1
    if is_rectilinear(vy, vz, n):
        return _rect_cover(vy, vz, n, hp, nhp)
    return _hm_cover(vy, vz, n, hp, nhp)
