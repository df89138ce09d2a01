"""Solver backends for the NMPC: CasADi IPOPT / fatrop on multiple shooting, alpaqa PANOC (ALM).

All of them solve the same :class:`~morph_gym.nmpc.model.OCP` and share one interface::

    backend = make_backend(ocp, cfg)             # builds (or loads from the cache) once
    result = backend.solve(x0, ps, guess)        # guess: (X (N+1, 15), U (N, 7), duals) or None

Compiled code is cached on disk by content (see :mod:`morph_gym.nmpc.cache`): a second start with
the same problem loads a shared library instead of compiling.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from morph_gym.nmpc.cache import cache_dir, alpaqa_cache_env, compile_lock
from morph_gym.nmpc.config import NMPCConfig
from morph_gym.nmpc.model import NPS, NU, NX, OCP

__all__ = ["SolveResult", "Backend", "MultipleShooting", "PanocBackend", "make_backend"]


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

def _ms_nlp(ocp: OCP, for_fatrop: bool):
    """The multiple-shooting NLP with variables ``[x0, u0, x1, u1, ..., xN]``.

    Constraint order per stage (fatrop's structure detection needs it): the gap
    ``x_{k+1} - F(x_k, u_k)`` first, then the stage's path constraints (rate bounds, geometry).
    """
    N = ocp.N
    X = [ca.SX.sym(f"x{k}", NX) for k in range(N + 1)]
    U = [ca.SX.sym(f"u{k}", NU) for k in range(N)]
    ps = ca.SX.sym("ps", NPS)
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
    nr = 6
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


def _content_key(*parts: Any) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"\0")
    return h.hexdigest()[:20]


class MultipleShooting(Backend):
    """IPOPT or fatrop through ``casadi.nlpsol``, the NLP's functions compiled to C and cached."""

    def __init__(self, ocp: OCP, cfg: NMPCConfig, solver: str, verbose: bool = True):
        super().__init__(ocp, cfg, verbose)
        self.name = solver
        t0 = time.perf_counter()
        nlp, self.lbg, self.ubg, eq = _ms_nlp(ocp, solver == "fatrop")
        self.nw = nlp["x"].shape[0]
        nG = ocp.G.size1_out(0) if ocp.G is not None else 0
        self.gmap, self.xmap = _shift_maps(ocp.N, nG)
        assert self.gmap.size == self.lbg.size and self.xmap.size == self.nw
        opts = dict(cfg.solver_options.get(solver, {}))
        self.timeout = cfg.timeout
        if solver == "ipopt":
            ip = {"print_level": 0, "sb": "yes", "max_iter": int(opts.pop("max_iter", 100)),
                  "tol": float(opts.pop("tol", 1e-4)),
                  "acceptable_tol": float(opts.pop("acceptable_tol", 1e-2)),
                  "acceptable_iter": int(opts.pop("acceptable_iter", 3)),
                  "max_cpu_time": float(cfg.timeout),
                  "warm_start_init_point": "yes", "warm_start_bound_push": 1e-6,
                  "warm_start_mult_bound_push": 1e-6, "mu_init": float(opts.pop("mu_init", 1e-2)),
                  "mu_strategy": str(opts.pop("mu_strategy", "adaptive")),
                  "linear_solver": str(opts.pop("linear_solver", "mumps"))}
            ip.update(opts)
            sopts = {"ipopt": ip, "print_time": False, "error_on_fail": False}
        else:
            fo = {"print_level": 0, "max_iter": int(opts.pop("max_iter", 100)),
                  "tol": float(opts.pop("tol", 1e-4))}
            fo.update(opts)
            sopts = {"fatrop": fo, "structure_detection": "auto", "equality": eq,
                     "print_time": False, "error_on_fail": False}
        self.sopts = sopts
        self.accept_feasible = cfg.accept_feasible
        self.feas_tol = cfg.feasibility_tol
        self.solver = self._compile(nlp, solver, sopts)
        self.build_seconds = time.perf_counter() - t0

    def _compile(self, nlp, solver, sopts):
        plain = ca.nlpsol("nmpc", solver, nlp, sopts)
        if not self.cfg.codegen:
            return plain
        key = _content_key(ca.__version__, solver, self.ocp.formulation,
                           ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
                           .serialize())
        d = cache_dir("casadi")
        so = d / f"nmpc_{solver}_{key}.so"
        if so.is_file():
            if self.verbose:
                _log(f"{solver}: loading cached compiled problem {so.name}")
            return ca.nlpsol("nmpc", solver, str(so), sopts)
        with compile_lock(d):
            if not so.is_file():
                t0 = time.perf_counter()
                if self.verbose:
                    _log(f"{solver}: compiling the {self.ocp.formulation} problem to C "
                         f"(once; cached in {d}) ...")
                src = d / f"nmpc_{solver}_{key}.c"
                cwd = os.getcwd()
                try:
                    os.chdir(d)
                    plain.generate_dependencies(src.name)
                finally:
                    os.chdir(cwd)
                tmp = d / f".{so.name}.{os.getpid()}.tmp"
                cmd = ["gcc", "-O1", "-fPIC", "-shared", str(src), "-o", str(tmp), "-lm"]
                subprocess.run(cmd, check=True, capture_output=True)
                os.replace(tmp, so)
                src.unlink(missing_ok=True)
                self.compiled = True
                if self.verbose:
                    _log(f"{solver}: compiled in {time.perf_counter() - t0:.1f} s -> {so.name}")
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

    def __init__(self, ocp: OCP, cfg: NMPCConfig, verbose: bool = True):
        super().__init__(ocp, cfg, verbose)
        import alpaqa

        t0 = time.perf_counter()
        N = ocp.N
        o = dict(cfg.solver_options.get("panoc", {}))
        sym = ca.SX if str(o.get("symbolic", "sx")).lower() == "sx" else ca.MX
        U = sym.sym("U", NU, N)
        p = sym.sym("p", NX + NPS)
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
        p0 = np.zeros(NX + NPS)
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
        tol = float(o.get("tolerance", 1e-3))
        self.panoc = alpaqa.PANOCSolver(
            {"stop_crit": alpaqa.FPRNorm, "max_iter": int(o.get("max_iter", 2000)),
             "max_time": float(cfg.timeout)},
            alpaqa.LBFGSDirection({"memory": int(o.get("lbfgs_memory", 20))}))
        self.almp = {"tolerance": tol, "dual_tolerance": float(o.get("dual_tolerance", tol)),
                     "initial_penalty": float(o.get("initial_penalty", 1e4)),
                     "max_iter": int(o.get("alm_max_iter", 20)), "max_time": float(cfg.timeout),
                     "print_interval": 0}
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


def make_backend(ocp: OCP, cfg: NMPCConfig, verbose: bool = True) -> Backend:
    """The backend named by ``cfg.solver`` for ``ocp``."""
    if cfg.solver in ("ipopt", "fatrop"):
        return MultipleShooting(ocp, cfg, cfg.solver, verbose)
    if cfg.solver == "panoc":
        return PanocBackend(ocp, cfg, verbose)
    raise ValueError(f"solver: unknown backend {cfg.solver!r}")
