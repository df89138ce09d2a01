"""Solver backends for the NMPC: SQP real-time iteration (HPIPM), CasADi IPOPT / fatrop on multiple
shooting, alpaqa PANOC (ALM).

All of them solve the same :class:`~morph_gym.nmpc.model.OCP` and share one interface::

    backend = make_backend(ocp, cfg)             # builds (or loads from the cache) once
    result = backend.solve(x0, ps, guess)        # guess: (X (N+1, 15), U (N, 7), duals) or None

Compiled code is cached on disk by content (see :mod:`morph_gym.cache`): a second start with
the same problem loads a shared library instead of compiling. Every option a backend reads comes
from ``cfg.solver_options[<solver>]`` (set in ``configs/nmpc/exact.yaml``; no defaults in code), and
a missing, unknown or ill-typed option raises ``ValueError`` when the backend is built.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from morph_gym.cache import (alpaqa_cache_env, compile_lock, content_key, cpu_model,
                             shared_library)
from morph_gym.nmpc.config import NMPCConfig, backend_options, check_pair
from morph_gym.nmpc.model import NMPC_RATE, NU, NX, OCP

__all__ = ["SolveResult", "Backend", "MultipleShooting", "PanocBackend", "RTIBackend",
           "make_backend"]


def _log(msg: str) -> None:
    print(f"[morph_gym.nmpc] {msg}", file=sys.stderr, flush=True)


@dataclass
class SolveResult:
    """Outcome of one solve: the plan, whether it is usable, and the work it took."""

    X: np.ndarray
    U: np.ndarray
    success: bool
    status: str
    iterations: int
    seconds: float
    duals: Any = None
    cost: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)


class Backend:
    """Common part: problem sizes and the cache key of the formulation."""

    name = "base"
    # whether a failed solve's iterate is still a trajectory of the model (its states simulated
    # from its inputs), so that it can warm-start the next solve (NMPCPolicy)
    iterate_is_trajectory = False

    def __init__(self, ocp: OCP, cfg: NMPCConfig, verbose: bool = True):
        self.ocp, self.cfg, self.verbose = ocp, cfg, verbose
        self.N = ocp.N
        self.build_seconds = 0.0
        self.compiled = False       # True when this start compiled code (False: loaded or none)

    def solve(self, x0: np.ndarray, ps: np.ndarray, guess=None) -> SolveResult:
        raise NotImplementedError


# --------------------------------------------------------------------------------------------
# Multiple shooting: IPOPT and fatrop
# --------------------------------------------------------------------------------------------

def _ms_nlp(ocp: OCP):
    """The multiple-shooting NLP with variables ``[x0, u0, x1, u1, ..., xN]``.

    Constraint order per stage (fatrop's structure detection needs it): the gap
    ``x_{k+1} - F(x_k, u_k)`` first, then the stage's path constraints (rate bounds, geometry).
    """
    N = ocp.N
    X = [ca.SX.sym(f"x{k}", NX) for k in range(N + 1)]
    U = [ca.SX.sym(f"u{k}", NU) for k in range(N)]
    ps = ca.SX.sym("ps", ocp.nps)
    w, g, lbg, ubg, eq = [], [], [], [], []
    J = 0
    nG = ocp.G.size1_out(0) if ocp.G is not None else 0
    for k in range(N):
        w += [X[k], U[k]]
        gap = X[k + 1] - ocp.F(X[k], U[k])
        g.append(gap)
        lbg += [0.0] * NX
        ubg += [0.0] * NX
        eq += [True] * NX
        g.append(ocp.R(X[k], U[k]))
        lbg += list(-ocp.rate_bound)
        ubg += list(ocp.rate_bound)
        eq += [False] * len(ocp.rate_bound)
        if ocp.G is not None and k >= 1:
            g.append(ocp.G(X[k], ps))
            lbg += [-np.inf] * nG
            ubg += [0.0] * nG
            eq += [False] * nG
        J += ocp.L(X[k], U[k], ps)
        if k >= 1:
            J += ocp.M(X[k], ps)
            if ocp.P is not None:
                r = ocp.P(X[k], ps)
                J += ocp.penalty * ca.dot(r, r)
    w.append(X[N])
    J += ocp.M(X[N], ps)
    if ocp.P is not None:
        r = ocp.P(X[N], ps)
        J += ocp.penalty * ca.dot(r, r)
    if ocp.G is not None:
        g.append(ocp.G(X[N], ps))
        lbg += [-np.inf] * nG
        ubg += [0.0] * nG
        eq += [False] * nG
    nlp = {"x": ca.vertcat(*w), "p": ps, "f": J, "g": ca.vertcat(*g)}
    return nlp, np.array(lbg), np.array(ubg), eq


def _shift_maps(N: int, nG: int) -> tuple[np.ndarray, np.ndarray]:
    """Index maps that shift the multipliers of constraints (g) and bounds (x) by one stage."""
    nr = NMPC_RATE.dim
    starts, k0 = [], 0
    for k in range(N):
        size = NX + nr + (nG if k >= 1 else 0)
        starts.append((k0, size))
        k0 += size
    term = (k0, nG)
    gmap = []
    for k in range(N):
        src = min(k + 1, N - 1)
        b, nb = starts[src]
        if k == 0:                       # stage 0 has no geometry block: take gap + rates only
            gmap += list(range(b, b + NX + nr))
        else:
            gmap += list(range(b, b + nb))
    gmap += list(range(term[0], term[0] + term[1]))
    step = NX + NU
    xmap = []
    for k in range(N):
        src = min(k + 1, N - 1)
        xmap += list(range(src * step, (src + 1) * step))
    xmap += list(range(N * step, N * step + NX))
    return np.array(gmap, dtype=int), np.array(xmap, dtype=int)


class MultipleShooting(Backend):
    """IPOPT or fatrop through ``casadi.nlpsol``, the NLP's functions compiled to C and cached."""

    def __init__(self, ocp: OCP, cfg: NMPCConfig, solver: str, verbose: bool = True):
        super().__init__(ocp, cfg, verbose)
        self.name = solver
        t0 = time.perf_counter()
        nlp, self.lbg, self.ubg, eq = _ms_nlp(ocp)
        self.nw = nlp["x"].shape[0]
        nG = ocp.G.size1_out(0) if ocp.G is not None else 0
        self.gmap, self.xmap = _shift_maps(ocp.N, nG)
        assert self.gmap.size == self.lbg.size and self.xmap.size == self.nw
        o = backend_options(cfg, solver)
        self.timeout = cfg.timeout
        if solver == "ipopt":
            ip = {"print_level": 0, "sb": "yes", "max_cpu_time": float(cfg.timeout),
                  "warm_start_init_point": "yes", **o}
            sopts = {"ipopt": ip, "print_time": False, "error_on_fail": False}
        else:
            sopts = {"fatrop": {"print_level": 0, **o}, "structure_detection": "auto",
                     "equality": eq, "print_time": False, "error_on_fail": False}
        self.sopts = sopts
        self.accept_feasible = cfg.accept_feasible
        self.feas_tol = cfg.feasibility_tol
        self.solver = self._compile(nlp, solver, sopts)
        self.build_seconds = time.perf_counter() - t0

    def _compile(self, nlp, solver, sopts):
        plain = ca.nlpsol("nmpc", solver, nlp, sopts)
        if not self.cfg.codegen:
            return plain
        key = content_key(ca.__version__, solver, self.ocp.formulation,
                           ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
                           .serialize())
        so, self.compiled = shared_library(f"nmpc_{solver}_{key}", plain.generate_dependencies,
                                            f"{solver}: the {self.ocp.formulation} problem",
                                            self.verbose)
        return ca.nlpsol("nmpc", solver, str(so), sopts)

    def pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        w = np.empty(self.nw)
        step = NX + NU
        for k in range(self.N):
            w[k * step:k * step + NX] = X[k]
            w[k * step + NX:(k + 1) * step] = U[k]
        w[self.N * step:] = X[self.N]
        return w

    def unpack(self, w: np.ndarray):
        step = NX + NU
        X = np.empty((self.N + 1, NX))
        U = np.empty((self.N, NU))
        for k in range(self.N):
            X[k] = w[k * step:k * step + NX]
            U[k] = w[k * step + NX:(k + 1) * step]
        X[self.N] = w[self.N * step:]
        return X, U

    def bounds(self, x0: np.ndarray):
        lbx = np.full(self.nw, -np.inf)
        ubx = np.full(self.nw, np.inf)
        step = NX + NU
        for k in range(self.N):
            lbx[k * step + NX:(k + 1) * step] = self.ocp.u_lb
            ubx[k * step + NX:(k + 1) * step] = self.ocp.u_ub
        lbx[:NX] = x0
        ubx[:NX] = x0
        return lbx, ubx

    def solve(self, x0, ps, guess=None) -> SolveResult:
        X, U, duals = guess
        lbx, ubx = self.bounds(x0)
        w0 = np.clip(self.pack(X, U), lbx, ubx)
        args = dict(x0=w0, p=ps, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        if duals is not None:
            lam_g, lam_x = duals
            args["lam_g0"], args["lam_x0"] = lam_g[self.gmap], lam_x[self.xmap]
            args["lam_x0"][:NX] = 0.0
        t0 = time.perf_counter()
        sol = self.solver(**args)
        dt = time.perf_counter() - t0
        st = self.solver.stats()
        status = str(st.get("return_status", "unknown"))
        ok = bool(st.get("success", False)) or status in ("Solved_To_Acceptable_Level",)
        w = np.asarray(sol["x"]).ravel()
        gv = np.asarray(sol["g"]).ravel()
        viol = float(max(np.max(self.lbg - gv, initial=0.0), np.max(gv - self.ubg, initial=0.0),
                         np.max(lbx - w, initial=0.0), np.max(w - ubx, initial=0.0)))
        if not ok and self.accept_feasible and np.isfinite(viol) and viol <= self.feas_tol:
            ok, status = True, f"feasible ({status})"     # safe, if not optimal: use it
        Xs, Us = self.unpack(w)
        it = int(st.get("iter_count", st.get("iterations", {}).get("iter_count", -1))
                 if isinstance(st.get("iterations"), dict) else st.get("iter_count", -1))
        return SolveResult(Xs, Us, ok, status, it, dt,
                           (np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()),
                           float(sol["f"]), {"violation": viol})


# --------------------------------------------------------------------------------------------
# Single shooting: alpaqa PANOC inside ALM (the paper's method, OpEn's design)
# --------------------------------------------------------------------------------------------

class PanocBackend(Backend):
    """alpaqa: PANOC + L-BFGS on single shooting; rate bounds by ALM, ``[h]_+`` products (paper)
    or the exact geometry constraints by the quadratic-penalty method, input bounds as the box."""

    name = "panoc"
    iterate_is_trajectory = True       # single shooting: the states are simulated from the inputs

    def __init__(self, ocp: OCP, cfg: NMPCConfig, verbose: bool = True):
        super().__init__(ocp, cfg, verbose)
        import alpaqa

        t0 = time.perf_counter()
        N = ocp.N
        o = backend_options(cfg, "panoc")
        if o["symbolic"] not in ("sx", "mx"):
            raise ValueError(f"solver_options.panoc.symbolic: expected sx or mx, "
                             f"got {o['symbolic']!r}")
        sym = ca.SX if o["symbolic"] == "sx" else ca.MX
        U = sym.sym("U", NU, N)
        p = sym.sym("p", NX + ocp.nps)
        x0, ps = p[:NX], p[NX:]
        if sym is ca.SX:     # unrolled: slower to compile (once, cached), faster to run
            xs = [x0]
            for k in range(N):
                xs.append(ocp.F(xs[-1], U[:, k]))
            Xa, Xn = ca.horzcat(*xs[:N]), ca.horzcat(*xs[1:])
        else:                # mapaccum: compiles in seconds
            Xn = ocp.F.mapaccum("roll", N)(x0, U)              # x_1 .. x_N
            Xa = ca.horzcat(x0, Xn[:, :N - 1])                # x_0 .. x_{N-1}
        Lm = ocp.L.map(N)
        Mm = ocp.M.map(N)
        Rm = ocp.R.map(N)
        J = ca.sum2(Lm(Xa, U, ca.repmat(ps, 1, N))) + ca.sum2(Mm(Xn, ca.repmat(ps, 1, N)))
        g_alm = ca.vec(Rm(Xa, U))
        rb = np.tile(ocp.rate_bound, N)
        if ocp.P is not None:
            g_pen = ca.vec(ocp.P.map(N)(Xn, ca.repmat(ps, 1, N)))
        else:
            g_pen = ca.vec(ocp.G.map(N)(Xn, ca.repmat(ps, 1, N)))
        npen = g_pen.shape[0]
        u_lb = np.tile(ocp.u_lb, N)
        u_ub = np.tile(ocp.u_ub, N)
        p0 = np.zeros(NX + ocp.nps)
        prob = (alpaqa.minimize(J, ca.vec(U))
                .subject_to_box((u_lb, u_ub))
                .subject_to_penalty(g_pen, (np.full(npen, -np.inf), np.zeros(npen)))
                .subject_to(g_alm, (-rb, rb))
                .with_param(p, p0)
                .with_name(f"morph_nmpc_{ocp.formulation}"))
        self.m_pen, self.m_alm = npen, g_alm.shape[0]
        with alpaqa_cache_env() as d, compile_lock(d):
            if self.verbose:
                _log(f"panoc: building the {ocp.formulation} problem (alpaqa compiles once and "
                     f"caches it in {d}) ...")
            self.problem = prob.compile(sym=sym.sym)
        self.panoc = alpaqa.PANOCSolver(
            {"stop_crit": alpaqa.FPRNorm, "max_iter": o["max_iter"],
             "max_time": float(cfg.timeout)},
            alpaqa.LBFGSDirection({"memory": o["lbfgs_memory"]}))
        self.almp = {"tolerance": o["tolerance"], "dual_tolerance": o["dual_tolerance"],
                     "initial_penalty": o["initial_penalty"],
                     "penalty_update_factor": o["penalty_update_factor"],
                     "max_iter": o["alm_max_iter"],
                     "max_time": float(cfg.timeout), "print_interval": 0}
        self.solver_alm = alpaqa.ALMSolver(self.almp, self.panoc)
        self.build_seconds = time.perf_counter() - t0
        self.compiled = None          # alpaqa decides (and prints) whether its cache had it

    def solve(self, x0, ps, guess=None) -> SolveResult:
        X, U, duals = guess
        self.problem.param = np.concatenate([x0, ps])
        u0 = np.clip(U, self.ocp.u_lb, self.ocp.u_ub).ravel()      # column k = u_k
        y0 = duals if duals is not None else np.zeros(self.m_pen + self.m_alm)
        t0 = time.perf_counter()
        u, y, st = self.solver_alm(self.problem, u0, y0)
        dt = time.perf_counter() - t0
        Us = np.asarray(u).reshape(self.N, NU)
        Xs = np.empty((self.N + 1, NX))
        Xs[0] = x0
        for k in range(self.N):
            Xs[k + 1] = np.asarray(self.ocp.F(Xs[k], Us[k])).ravel()
        status = str(st["status"])
        ok = status.endswith("Converged") and np.all(np.isfinite(Us))
        return SolveResult(Xs, Us, ok, status, int(st.get("inner", {}).get("iterations", 0)
                                                    if isinstance(st.get("inner"), dict) else 0),
                           dt, np.asarray(y), {"outer": int(st.get("outer_iterations", 0)),
                                               "eps": float(st.get("ε", np.nan)),
                                               "delta": float(st.get("δ", np.nan))})


# --------------------------------------------------------------------------------------------
# SQP real-time iteration: one structure-exploiting QP (HPIPM) per control step
# --------------------------------------------------------------------------------------------

_HPIPM_MODES = {"speed_abs": 0, "speed": 1, "balance": 2, "robust": 3}


class RTIBackend(Backend):
    """Sequential quadratic programming on the multiple-shooting problem, one (or a few) QP(s) per
    control step, each solved by HPIPM's Riccati-based interior point method (the real-time
    iteration of Diehl et al., the scheme acados uses).

    The cost is quadratic in ``(x, u)`` (the paper's cost is), so its Hessian is exact; the paper's
    penalty products enter by Gauss-Newton (``2 penalty J_r^T J_r``), so every QP is convex. The
    dynamics, rate bounds and geometry constraints are linearised at the shifted previous plan. A
    cold start (no previous plan) iterates up to ``cold_iter`` times; warm steps take ``sqp_iter``
    (1 = pure RTI); iterating stops early once a step is below ``step_tol`` or moves the first
    input by less than ``u0_tol`` of each input's half range, or when another QP taking as many
    HPIPM iterations as the last would exceed ``iter_budget`` (the step's bounded time). Geometry
    rows with more than ``screen`` of room at the linearisation point are left out of that QP.
    The stage data (Jacobians, Hessian blocks, residuals) is one CasADi function mapped over the
    horizon, generated as C and compiled with ``hpipm_qp.c`` into one cached library, so one SQP
    iteration is one C call.
    """

    name = "rti"

    def __init__(self, ocp: OCP, cfg: NMPCConfig, verbose: bool = True):
        super().__init__(ocp, cfg, verbose)
        import ctypes

        t0 = time.perf_counter()
        N = ocp.N
        o = backend_options(cfg, "rti")
        self.sqp_iter, self.cold_iter = o["sqp_iter"], o["cold_iter"]
        self.step_tol, self.screen = o["step_tol"], o["screen"]
        self.u0_tol, self.iter_budget = o["u0_tol"], o["iter_budget"]
        if ocp.walls:       # walls: about twice the rows near a wall, so fewer iterations a step
            self.iter_budget = int(cfg.exact["wall_iter_budget"])
        # the first input's step is measured in shares of each input's half range (action units)
        self._u_half = 0.5 * (np.asarray(ocp.u_ub, float) - np.asarray(ocp.u_lb, float))
        self.timeout = cfg.timeout
        reg = o["regularization"]
        nr = len(ocp.rate_bound)
        self.nG = ocp.G.size1_out(0) if ocp.G is not None else 0
        self.nr, self.ng = nr, nr + self.nG
        mode = o["mode"]
        if mode not in _HPIPM_MODES:
            raise ValueError(f"solver_options.rti.mode: expected one of {sorted(_HPIPM_MODES)}, "
                             f"got {mode!r}")
        if o["qp_warm_start"] not in (0, 1, 2):
            raise ValueError(f"solver_options.rti.qp_warm_start: expected 0 (off), 1 (primal) or "
                             f"2 (primal-dual), got {o['qp_warm_start']!r}")
        data = self._data_function(ocp, reg)
        key = content_key(ca.__version__, "rti", ocp.formulation, data.serialize())
        glue = _resource_text("hpipm_qp.c")
        cdir = os.path.dirname(ca.__file__)

        def generate(name: str) -> None:
            data.generate(name, {"with_header": False, "casadi_int": "long long int"})
            with open(name, "a") as fh:
                fh.write("\n" + glue)

        flags = ["-O3", "-march=native", f"-I{cdir}/include", f"-L{cdir}", "-lhpipm",
                 "-lblasfeo", f"-Wl,-rpath,{cdir}"]
        so, self.compiled = shared_library(
            f"nmpc_rti_{content_key(key, glue, flags, cpu_model())}", generate,
            f"rti: the {ocp.formulation} QP", verbose, flags)
        lib = ctypes.CDLL(str(so))
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        lib.morph_rti_create.restype = ctypes.c_void_p
        lib.morph_rti_create.argtypes = ([ctypes.c_int] * 7 + [ctypes.c_double] * 2
                                         + [ctypes.c_int] + [ctypes.c_double] * 2 + [dp] * 4)
        lib.morph_rti_qp.restype = ctypes.c_int
        lib.morph_rti_qp.argtypes = [ctypes.c_void_p, dp, dp, dp, ctypes.c_double, dp, dp, dp,
                                     ip, dp, ip]
        lib.morph_rti_free.argtypes = [ctypes.c_void_p]
        self.lib = lib
        g_lb = np.concatenate([-ocp.rate_bound, np.full(self.nG, -np.inf)])
        g_ub = np.concatenate([ocp.rate_bound, np.zeros(self.nG)])
        p = self._ptr
        self.handle = ctypes.c_void_p(lib.morph_rti_create(
            N, NX, NU, nr, self.nG, _HPIPM_MODES[mode],
            o["iter_max"], o["tol"], o["mu0"], o["qp_warm_start"], o["soft"], o["soft2"],
            p(g_lb), p(g_ub), p(np.asarray(ocp.u_lb, float)),
            p(np.asarray(ocp.u_ub, float))))
        self._dX = np.zeros((N + 1, NX))
        self._dU = np.zeros((N, NU))
        self._lam = np.zeros((N + 1, self.ng))
        self._iter = ctypes.c_int(0)
        self._rows = ctypes.c_int(0)
        self._viol = ctypes.c_double(0.0)
        self.build_seconds = time.perf_counter() - t0

    @staticmethod
    def _data_function(ocp: OCP, reg: float) -> ca.Function:
        """``(X, U, ps) ->`` the QP's stage data, dense, stacked by stage (see hpipm_qp.c)."""
        N = ocp.N
        nr = len(ocp.rate_bound)
        x, u, xn = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("xn", NX)
        ps = ca.SX.sym("ps", ocp.nps)

        def quadratic(cost, z):
            """Hessian and gradient of ``cost`` plus the Gauss-Newton penalty terms."""
            H, grad = ca.hessian(cost, z)
            if ocp.P is not None:
                r = ocp.P(x, ps)
                Jr = ca.jacobian(r, z)
                H = H + 2.0 * ocp.penalty * ca.mtimes(Jr.T, Jr)
                grad = grad + 2.0 * ocp.penalty * ca.mtimes(Jr.T, r)
            return H + reg * ca.SX.eye(z.shape[0]), grad

        z = ca.vertcat(x, u)
        H, grad = quadratic(ocp.L(x, u, ps) + ocp.M(x, ps), z)
        Fx = ocp.F(x, u)
        geo = ocp.G(x, ps) if ocp.G is not None else ca.SX(0, 1)
        gc = ca.vertcat(ocp.R(x, u), geo)
        stage = ca.Function("stage", [x, u, xn, ps], [ca.densify(e) for e in (
            ca.jacobian(Fx, x), ca.jacobian(Fx, u), Fx - xn, H[:NX, :NX], H[NX:, :NX],
            H[NX:, NX:], grad[:NX], grad[NX:], ca.jacobian(gc, x), ca.jacobian(gc, u), gc)])
        Ht, gt = quadratic(ocp.M(x, ps), x)
        gct = ca.vertcat(ca.SX.zeros(nr), geo)          # the terminal stage has no rate rows
        term = ca.Function("term", [x, ps], [ca.densify(e) for e in (
            Ht, gt, ca.jacobian(gct, x), gct)])
        # MX + map: the generated C loops over one stage function (compiles in seconds)
        Xs, Us, P = ca.MX.sym("X", NX, N + 1), ca.MX.sym("U", NU, N), ca.MX.sym("ps", ocp.nps)
        outs = stage.map(N)(Xs[:, :N], Us, Xs[:, 1:], ca.repmat(P, 1, N))
        return ca.Function("rti_qp_data", [Xs, Us, P], list(outs) + list(term(Xs[:, N], P)))

    def __del__(self):
        lib, h = getattr(self, "lib", None), getattr(self, "handle", None)
        if lib is not None and h is not None:
            lib.morph_rti_free(h)

    @staticmethod
    def _ptr(a: np.ndarray):
        import ctypes

        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _qp(self, X: np.ndarray, U: np.ndarray, ps: np.ndarray):
        """One QP at ``(X, U)``: (status, dX, dU, multipliers, QP iterations, rows, violation)."""
        import ctypes

        p = self._ptr
        X = np.ascontiguousarray(X, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        ps = np.ascontiguousarray(ps, dtype=float)
        st = self.lib.morph_rti_qp(self.handle, p(X), p(U), p(ps), self.screen, p(self._dX),
                                   p(self._dU), p(self._lam), ctypes.byref(self._iter),
                                   ctypes.byref(self._viol), ctypes.byref(self._rows))
        return (st, self._dX.copy(), self._dU.copy(), self._lam.copy(), int(self._iter.value),
                int(self._rows.value), float(self._viol.value))

    def solve(self, x0, ps, guess=None) -> SolveResult:
        X, U, duals = guess
        X = X.copy()
        X[0] = x0
        U = np.clip(U, self.ocp.u_lb, self.ocp.u_ub)
        iters = self.cold_iter if duals is None else self.sqp_iter
        t0 = time.perf_counter()
        ok, status, qp_iters, step, lam, n, rows, viol = False, "not run", 0, np.inf, None, 0, 0, 0.0
        for n in range(1, iters + 1):
            st, dX, dU, lam, it, rows, viol = self._qp(X, U, ps)
            qp_iters += it
            if st not in (0, 1):           # 1: max iterations, the iterate is still usable
                status = {2: "HPIPM: minimum step length", 3: "HPIPM: NaN"}.get(st, f"HPIPM {st}")
                ok = False
                break
            X, U = X + dX, U + dU
            step = float(max(np.max(np.abs(dX)), np.max(np.abs(dU))))
            ok, status = True, "solved" if st == 0 else "QP max iterations"
            # another iteration refines the far end of the plan, but once the input applied now
            # no longer moves it is not worth a QP (a cold start from hover: 2 QPs, not 3); and it
            # runs only if it should fit the step's budget (the count of HPIPM iterations, 0.3-0.5 ms
            # each, stands in for time, so that a rerun takes the same path)
            u0_step = float(np.max(np.abs(dU[0]) / self._u_half))
            if step < self.step_tol or u0_step < self.u0_tol \
                    or qp_iters + it > self.iter_budget \
                    or time.perf_counter() - t0 > self.timeout:
                break
        dt = time.perf_counter() - t0
        return SolveResult(X, U, ok, status, qp_iters, dt, lam if ok else None, float("nan"),
                           {"violation_at_linearisation": viol, "step": step, "qp_rows": rows,
                            "sqp_iterations": n})


def _resource_text(name: str) -> str:
    from importlib import resources

    return resources.files("morph_gym.nmpc").joinpath(name).read_text()


def make_backend(ocp: OCP, cfg: NMPCConfig, verbose: bool = True) -> Backend:
    """The backend named by ``cfg.solver`` for ``ocp``; ``ValueError`` for a pair in
    :data:`~morph_gym.nmpc.config.UNSUPPORTED` (a config made without the loader included)."""
    check_pair(cfg.formulation, cfg.solver)
    if cfg.solver in ("ipopt", "fatrop"):
        return MultipleShooting(ocp, cfg, cfg.solver, verbose)
    if cfg.solver == "panoc":
        return PanocBackend(ocp, cfg, verbose)
    if cfg.solver == "rti":
        return RTIBackend(ocp, cfg, verbose)
    raise ValueError(f"solver: unknown backend {cfg.solver!r}")
