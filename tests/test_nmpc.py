"""The NMPC expert on the env's honest checker (docs/nmpc.md).

The compiled solver is built (or loaded from the on-disk cache) once per module; the closed-loop
scenario runs are marked ``slow``. Timings are measured by ``python -m morph_gym.nmpc.bench``, not
asserted here.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import morph_gym  # noqa: F401  (registers the env ids)
from morph_gym.config import load_file
from morph_gym.layout import A_ARMS, A_PITCH, A_ROLL, A_THRUST, OBS, STATE
from morph_gym.nmpc import NMPCConfig, NMPCPolicy, load_nmpc_config, obs_to_problem
from morph_gym.nmpc import policy as policy_module
from morph_gym.nmpc.config import OPTION_TYPES, SOLVERS, UNSUPPORTED
from morph_gym.nmpc.model import NMPC_STATE, NU, NX, build_ocp
from morph_gym.nmpc.solvers import SolveResult

ROOT = Path(__file__).resolve().parents[1]

# load_nmpc_config("paper").to_dict() as it was when paper.yaml repeated exact.yaml in full, plus
# the solver options whose values the backends held in code (acceptable_iter, mu_init,
# mu_strategy, linear_solver and the warm-start pushes of IPOPT, PANOC's dual_tolerance, RTI's
# qp_warm_start), with the same values; initial_penalty was the string "1.0e4". RTI's u0_tol and
# iter_budget (when a cold start stops iterating), PANOC's penalty_update_factor (alpaqa's own
# default), the paper section's fold_horizon / fold_reach, the exact section's axis_approach,
# noise_margin, noise_room and filter, and new_episode_on_command are the keys added since; the
# paper formulation's fold reference moved from fold_distance 1.5 m (fold_margin 0.02) to
# fold_horizon.
PAPER_CONFIG = {
    "formulation": "paper", "solver": "fatrop", "horizon": 40, "ts": 0.05,
    "weights": {"state": [5, 5, 9, 9, 9, 9, 1, 1],
                "input": {"roll": 5, "pitch": 5, "thrust": 10, "arms": 9},
                "rate": {"roll": 20, "pitch": 20, "thrust": 20, "arms": 10},
                "centre": [0, 10, 10], "centre_radius": 1.0},
    "paper": {"d_safe": 0.3, "tighten": 0.0, "normalise": True, "penalty": 2000.0,
              "fold_distance": 0.0, "fold_horizon": True, "fold_reach": 0.01,
              "fold_margin": 0.0, "multistart": False},
    "exact": {"margin": 0.003, "margin_room": 0.3, "margin_max": 0.03, "slab_margin": 0.1,
              "funnel_gain": 100.0, "fold_distance": 1.5, "fold_margin": 0.06, "unfold_gap": 0.1,
              "hold_impassable": True, "hold_gap": 0.1, "multistart": False, "guess_speed": 1.0,
              "axis_approach": True, "noise_margin": 2.0, "noise_room": 0.3,
              "filter": {"gain_position": 0.2, "gain_velocity": 0.5, "gain_attitude": 0.5,
                         "gain_arms": 0.5, "jump": 0.3},
              "prefer_x_ratio": 1.1, "prefer_level_ratio": 1.05, "wall_corners": 4,
              "approach_gap": 0.3, "align_tol": 0.12, "wall_iter_budget": 8},
    "solver_options": {
        "ipopt": {"max_iter": 100, "tol": 1e-4, "acceptable_tol": 1e-2, "acceptable_iter": 3,
                  "mu_init": 1e-2, "mu_strategy": "adaptive", "linear_solver": "mumps",
                  "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6},
        "fatrop": {"max_iter": 100, "tol": 1e-4, "mu_init": 1e-3},
        "panoc": {"tolerance": 1e-3, "dual_tolerance": 1e-3, "max_iter": 2000,
                  "alm_max_iter": 20, "initial_penalty": 1e4, "penalty_update_factor": 10.0,
                  "lbfgs_memory": 20,
                  "symbolic": "sx"},
        "rti": {"sqp_iter": 1, "cold_iter": 3, "step_tol": 1e-4, "u0_tol": 0.02,
                "iter_budget": 20, "mode": "speed_abs",
                "tol": 1e-3, "iter_max": 50, "mu0": 100.0, "qp_warm_start": 0, "screen": 0.5,
                "regularization": 1e-6, "soft": 100.0, "soft2": 100.0}},
    "timeout": 1.0, "warm_start": True, "warm_start_duals": True, "codegen": True,
    "accept_feasible": True, "feasibility_tol": 1e-6, "new_episode_on_command": True,
    "latency_steps": 0,
    "thrust_adaptation": 0.0,
}


@pytest.fixture(scope="module")
def expert_env():
    env = gym.make("MorphEntrancePaper-v0", scenario="spherical")
    yield env
    env.close()


@pytest.fixture(scope="module")
def expert(expert_env):
    """The default expert, built once for the module (the backend is shared in-process)."""
    return NMPCPolicy(expert_env)


# The expert's own goal sequencing (MorphEntrance-v0's): under the paper's (MorphEntrancePaper-v0),
# which keeps goal 1 until the vehicle is within 0.2 m of it, the expert reaches scenario 1's
# goal 2 after the 10.5 s.
ENTRANCE_RULE = {"sim": {"goal_sequencing": "entrance"}}


def run(policy, scenario: str, overrides=None):
    env = gym.make("MorphEntrancePaper-v0", scenario=scenario, overrides=overrides)
    obs, info = env.reset(seed=0)
    policy.reset()
    rows = []
    for _ in range(env.unwrapped.max_episode_steps):
        a, _ = policy.predict(obs, deterministic=True)
        assert a.dtype == np.float32 and env.action_space.contains(a)
        obs, _, term, trunc, info = env.step(a)
        s = env.unwrapped.state
        rows.append({**{k: info[k] for k in ("collision", "clearance", "width_front", "width_rear",
                                             "entrances_passed", "distance_to_entrance")},
                     "x": s[0], "arms": s[8:12].copy()})
        if term or trunc:
            break
    sc = env.unwrapped.scenario
    env.close()
    return rows, info, sc


def test_config_overrides_and_validation():
    cfg = load_nmpc_config("paper", solver="ipopt", horizon=30)
    assert (cfg.formulation, cfg.solver, cfg.horizon) == ("paper", "ipopt", 30)
    with pytest.raises(ValueError, match="horizonn"):
        load_nmpc_config(horizonn=3)
    with pytest.raises(ValueError, match="solver"):
        load_nmpc_config(solver="snopt")


def test_paper_yaml_states_only_its_differences():
    raw = load_file(ROOT / "configs" / "nmpc" / "paper.yaml")
    assert raw["extends"] == "exact.yaml"
    assert set(raw) == {"extends", "formulation", "solver", "weights", "paper", "exact"}
    cfg = load_nmpc_config("paper")
    assert cfg.to_dict() == PAPER_CONFIG
    assert load_nmpc_config(ROOT / "configs" / "nmpc" / "paper.yaml") == cfg


def test_solver_options_are_all_in_yaml():
    """exact.yaml sets exactly the options each backend reads (the backends have no defaults)."""
    cfg = load_nmpc_config()
    assert set(cfg.solver_options) == set(SOLVERS)
    for s in SOLVERS:
        assert set(cfg.solver_options[s]) == set(OPTION_TYPES[s]), s
        for k, v in cfg.solver_options[s].items():
            assert isinstance(v, OPTION_TYPES[s][k]), (s, k, v)


def test_unknown_solver_option_raises_with_its_path(tmp_path):
    with pytest.raises(ValueError, match=r"solver_options\.rti\.sqp_iterr"):
        load_nmpc_config(solver_options={"rti": {"sqp_iterr": 2}})
    with pytest.raises(ValueError, match=r"solver_options\.snopt"):
        load_nmpc_config(solver_options={"snopt": {}})
    user = tmp_path / "mine.yaml"
    user.write_text("extends: paper\nsolver_options:\n  fatrop: {max_iterr: 3}\n")
    with pytest.raises(ValueError, match=r"mine\.yaml.*solver_options\.fatrop\.max_iterr"):
        load_nmpc_config(user)
    user.write_text("extends: paper\nhorizon: 30\n")
    cfg = load_nmpc_config(user)
    assert (cfg.formulation, cfg.solver, cfg.horizon) == ("paper", "fatrop", 30)
    with pytest.raises(ValueError, match=r"solver_options\.panoc\.initial_penalty.*1\.0e\+4"):
        load_nmpc_config(solver_options={"panoc": {"initial_penalty": "1.0e4"}})
    with pytest.raises(ValueError, match=r"solver_options\.rti\.iter_max.*integer"):
        load_nmpc_config(solver_options={"rti": {"iter_max": 2.5}})


def test_backend_refuses_missing_or_unknown_options(expert_env):
    """A config built around the loader (no merge) still cannot hand a backend a default or a
    typo: the backend checks its options when it is built."""
    d = load_nmpc_config(horizon=5, codegen=False).to_dict()
    del d["solver_options"]["rti"]["screen"]
    with pytest.raises(ValueError, match=r"solver_options\.rti: missing \['screen'\]"):
        NMPCConfig.from_dict(d)
    cfg = load_nmpc_config(horizon=5, codegen=False)
    opts = {**cfg.solver_options, "rti": {**cfg.solver_options["rti"], "sqp_iterr": 2}}
    bad = dataclasses.replace(cfg, solver_options=opts)
    with pytest.raises(ValueError, match=r"solver_options\.rti\.sqp_iterr"):
        NMPCPolicy(expert_env, config=bad, verbose=False)


@pytest.fixture
def no_build(monkeypatch):
    """NMPCPolicy without building a solver: the config logic alone (a private backend cache, so
    the stand-in never reaches another test)."""
    monkeypatch.setattr(policy_module, "_BACKENDS", {})

    def fake_backend(ocp, cfg, verbose=True):
        return types.SimpleNamespace(ocp=ocp, name=cfg.solver, build_seconds=0.0, compiled=False,
                                     iterate_is_trajectory=False)

    monkeypatch.setattr(policy_module, "make_backend", fake_backend)


def test_formulation_keyword_is_the_packaged_file(expert_env, no_build):
    paper = NMPCPolicy(expert_env, formulation="paper", verbose=False)
    assert paper.cfg == NMPCPolicy.from_config("paper", expert_env, verbose=False).cfg
    assert paper.cfg == load_nmpc_config("paper") and paper.cfg.to_dict() == PAPER_CONFIG
    # other overrides merge on top of the chosen formulation's file
    tuned = NMPCPolicy(expert_env, formulation="paper", horizon=30, verbose=False).cfg
    assert tuned == load_nmpc_config("paper", horizon=30)
    assert (tuned.solver, tuned.horizon, tuned.weights["centre_radius"]) == ("fatrop", 30, 1.0)
    assert NMPCPolicy(expert_env, formulation="exact", verbose=False).cfg == load_nmpc_config()
    with pytest.raises(ValueError, match="formulation"):
        NMPCPolicy(expert_env, formulation="papr", verbose=False)


@pytest.mark.parametrize("pair", [("exact", "panoc"), ("paper", "rti")])
def test_unsupported_pair_refuses_at_construction(expert_env, pair):
    """The pairs that do not fly the paper scenarios (docs/nmpc.md) refuse, saying what to use."""
    assert pair in UNSUPPORTED
    form, solver = pair
    msg = rf"{solver} with the {form} formulation is not supported: .* use solver"
    with pytest.raises(ValueError, match=msg):
        NMPCPolicy(expert_env, formulation=form, solver=solver, verbose=False)
    with pytest.raises(ValueError, match=msg):
        load_nmpc_config(form, solver=solver)
    around = dataclasses.replace(load_nmpc_config(form, horizon=5, codegen=False), solver=solver)
    with pytest.raises(ValueError, match=msg):         # a config made around the loader too
        NMPCPolicy(expert_env, config=around, verbose=False)


def test_every_other_pair_is_accepted():
    for form in ("exact", "paper"):
        for solver in SOLVERS:
            if (form, solver) not in UNSUPPORTED:
                assert load_nmpc_config(form, solver=solver).solver == solver
    assert set(UNSUPPORTED) == {("exact", "panoc"), ("paper", "rti")}


def test_model_matches_simulator(cfg):
    """One RK4 step of the CasADi model equals one env step (same formulas, same constants)."""
    env = gym.make("MorphEntrancePaper-v0", scenario="spherical")
    obs, _ = env.reset(seed=0)
    ocp = build_ocp(env.unwrapped.cfg, load_nmpc_config())
    a = np.array([0.3, 0.5, 0.4, 0.2, -0.1, 0.3, 0.0], dtype=np.float32)
    s0 = env.unwrapped.state
    obs1, *_ = env.step(a)
    x0, _ = obs_to_problem(obs, env.unwrapped.cfg, ocp_cfg := load_nmpc_config())
    from morph_gym.core import action_to_command
    u = action_to_command(a, env.unwrapped.cfg)
    for i in (A_ROLL, A_PITCH):              # the env's per-step rate limit from a level start
        u[i] = np.clip(u[i], -0.1, 0.1)
    arms, pos = STATE["arms"], STATE["position"]
    u[A_ARMS:] = s0[arms] + np.clip(u[A_ARMS:] - s0[arms], -0.25, 0.25)
    x1 = np.asarray(ocp.F(x0, u)).ravel()
    s1 = env.unwrapped.state
    assert np.allclose(x1[NMPC_STATE["position"]], s1[pos] - s0[pos], atol=1e-9)
    rest = slice(STATE.start("velocity"), STATE.dim)       # the NMPC state starts with STATE
    assert np.allclose(x1[rest], s1[rest], atol=1e-9)
    assert ocp_cfg.ts == env.unwrapped.cfg.sim.dt
    env.close()


def test_action_in_space_and_stats(expert, expert_env):
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    for _ in range(3):
        a, state = expert.predict(obs, deterministic=True)
        assert state is None and a.shape == (7,) and a.dtype == np.float32
        assert expert_env.action_space.contains(a)
        obs, *_ = expert_env.step(a)
    a1, _ = expert.predict(obs[None, :], episode_start=np.array([False]))
    assert a1.shape == (1, 7) and a1.dtype == np.float32
    st = expert.stats
    for k in ("solve_ms_mean", "solve_ms_p95", "solve_ms_max", "fallbacks", "iterations_mean"):
        assert k in st
    assert st["solves"] >= 3


def test_solver_failure_falls_back(expert, expert_env, monkeypatch):
    """A failing (then crashing) solver: the shifted previous plan is used and counted."""
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    a0, _ = expert.predict(obs)
    obs, *_ = expert_env.step(a0)
    plan = expert._plan
    before = expert.stats["fallbacks"]
    N = expert.N

    def failing(x0, ps, guess=None):
        return SolveResult(np.zeros((N + 1, NX)), np.full((N, NU), np.nan), False,
                           "Injected_Failure", 0, 1e-3)

    monkeypatch.setattr(expert.backend, "solve", failing)
    a1, _ = expert.predict(obs)
    assert expert_env.action_space.contains(a1)
    from morph_gym.core import command_to_action
    expected = command_to_action(plan.U[1], expert.env_cfg).astype(np.float32)
    assert np.allclose(a1, expected, atol=1e-5)
    obs, *_ = expert_env.step(a1)

    def crashing(x0, ps, guess=None):
        raise RuntimeError("boom")

    monkeypatch.setattr(expert.backend, "solve", crashing)
    a2, _ = expert.predict(obs)
    assert expert_env.action_space.contains(a2) and np.all(np.isfinite(a2))
    st = expert.stats
    assert st["fallbacks"] == before + 2
    assert st["failures"].get("Injected_Failure") == 1


@pytest.mark.parametrize("field,offset,value", [
    ("last_command", 1, np.nan), ("last_command", 2, np.nan), ("arms", 0, np.nan),
    ("arms", 3, np.inf), ("goal_offset", 0, np.nan), ("wall_thickness", 0, -np.inf)])
def test_non_finite_observation_raises_before_the_solver(expert, expert_env, monkeypatch,
                                                         field, offset, value):
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    expert.predict(obs)
    plan, fallbacks, solves = expert._plan, expert.stats["fallbacks"], expert.stats["solves"]

    def untouchable(*args, **kwargs):
        raise AssertionError("the solver was called with a bad observation")

    monkeypatch.setattr(expert.backend, "solve", untouchable)
    bad = obs.copy()
    bad[OBS.start(field) + offset] = value
    with pytest.raises(ValueError, match=rf"obs: non-finite entries: {field}\[{offset}\]"):
        expert.predict(bad)
    with pytest.raises(ValueError, match=rf"{field}\[{offset}\]"):
        expert.predict(bad[None, :])
    assert expert._plan is plan
    assert expert.stats["fallbacks"] == fallbacks and expert.stats["solves"] == solves


@pytest.mark.parametrize("shape", [(OBS.dim - 1,), (OBS.dim + 1,), (2, OBS.dim), ()])
def test_wrong_shape_observation_raises(expert, shape):
    with pytest.raises(ValueError, match="obs: expected shape"):
        expert.predict(np.zeros(shape))


@pytest.mark.slow
def test_failed_solve_leaves_no_poisoned_solver(expert, expert_env, monkeypatch):
    """A QP that goes NaN (a non-finite previous command reaching the solver, which the policy
    does not let through) is a counted fallback, and it leaves the shared RTI workspace clean:
    the same policy after reset and a new policy of the same configuration both fly scenario 1."""
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    before = expert.stats["fallbacks"]
    real = expert.backend.solve

    def nan_command(x0, ps, guess=None):
        x0 = x0.copy()
        x0[NMPC_STATE["last_command"]] = np.nan
        return real(x0, ps, guess)

    monkeypatch.setattr(expert.backend, "solve", nan_command)
    for _ in range(2):
        a, _ = expert.predict(obs)
        assert expert_env.action_space.contains(a) and np.all(np.isfinite(a))
    monkeypatch.undo()
    st = expert.stats
    assert st["fallbacks"] == before + 2 and st["failures"].get("HPIPM: NaN", 0) >= 2
    for policy in (expert, NMPCPolicy(expert_env, verbose=False)):
        assert policy.backend is expert.backend          # the one shared workspace
        policy.reset_stats()
        rows, info, _ = run(policy, "spherical", ENTRANCE_RULE)
        assert info["is_success"] and not any(r["collision"] for r in rows)
        assert policy.stats["fallbacks"] == 0


def test_cold_start_stops_on_the_first_input_and_the_budget(expert, expert_env, monkeypatch):
    """A cold start from hover iterates until the applied input stops moving (u0_tol), never
    past cold_iter, and starts no QP that would exceed iter_budget HPIPM iterations."""
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    x0, ps = obs_to_problem(obs, expert.env_cfg, expert.cfg)
    b = expert.backend

    def cold(**attrs):
        for k, v in attrs.items():
            monkeypatch.setattr(b, k, v)
        r = b.solve(x0, ps, expert._guess(x0))
        monkeypatch.undo()
        assert r.success
        return r

    full = cold(u0_tol=0.0, iter_budget=10**6)
    assert full.extra["sqp_iterations"] == b.cold_iter == 3
    default = cold()
    assert default.extra["sqp_iterations"] == 2 and default.iterations <= b.iter_budget
    assert default.iterations < full.iterations
    # the input it applies is the converged one to well within the tolerance
    assert np.max(np.abs(default.U[0] - full.U[0]) / b._u_half) < b.u0_tol
    one = cold(u0_tol=0.0, iter_budget=0)
    assert one.extra["sqp_iterations"] == 1


def test_build_warms_up_and_leaves_a_clean_policy(expert_env):
    """A new backend takes a throw-away first step and freezes the heap; the policy starts with
    no plan and no statistics."""
    import gc

    policy = NMPCPolicy(expert_env, verbose=False, horizon=8)
    assert policy._plan is None and policy._last_action is None
    st = policy.stats
    assert st["solves"] == 0 and st["fallbacks"] == 0 and st["failures"] == {}
    assert gc.get_freeze_count() > 0


def test_no_garbage_collection_inside_predict(expert, expert_env, monkeypatch):
    """With the collector due at every allocation, none runs while the expert solves; the
    collector's state is the caller's again afterwards."""
    import gc

    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    inside, during = {"now": False}, []
    real = expert.backend.solve

    def solve(*args, **kwargs):
        inside["now"] = True
        try:
            return real(*args, **kwargs)
        finally:
            inside["now"] = False

    def seen(phase, info):
        if phase == "start":
            during.append(inside["now"])

    monkeypatch.setattr(expert.backend, "solve", solve)
    threshold = gc.get_threshold()
    gc.callbacks.append(seen)
    try:
        gc.set_threshold(1)
        for _ in range(3):
            a, _ = expert.predict(obs)
            assert gc.isenabled()
            obs, *_ = expert_env.step(a)
        gc.disable()
        expert.predict(obs)
        assert not gc.isenabled()
        gc.enable()
    finally:
        gc.set_threshold(*threshold)
        gc.callbacks.remove(seen)
        gc.enable()
    assert during and not any(during)        # collections ran, but none inside a solve


def test_rti_rejects_an_unknown_hpipm_mode(expert_env):
    with pytest.raises(ValueError, match="rti.mode"):
        NMPCPolicy(expert_env, verbose=False, horizon=5, solver_options={"rti": {"mode": "fast"}})
    with pytest.raises(ValueError, match="rti.qp_warm_start"):
        NMPCPolicy(expert_env, verbose=False, horizon=5,
                   solver_options={"rti": {"qp_warm_start": 3}})


def test_new_episode_detected(expert, expert_env):
    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    for _ in range(5):
        a, _ = expert.predict(obs)
        obs, *_ = expert_env.step(a)
    assert expert._plan is not None
    obs, _ = expert_env.reset(seed=1)
    assert expert._is_new_episode(obs)


@pytest.mark.slow
def test_scenario1_spherical(expert, cfg):
    rows, info, sc = run(expert, "spherical", ENTRANCE_RULE)
    assert info["entrances_passed"] == 2 and not info["collision"]
    assert info["is_success"]
    assert min(r["clearance"] for r in rows) >= 0.0
    x = np.array([r["x"] for r in rows])
    wf = np.array([r["width_front"] for r in rows])
    wr = np.array([r["width_rear"] for r in rows])
    for e in sc.entrances:
        near = np.abs(x - e.center[0]) <= 0.5 * e.thickness + cfg.vehicle.front_extent
        assert near.any()
        assert wf[near].max() <= e.opening_width + 1e-9
        assert wr[near].max() <= e.opening_width + 1e-9
    after = x > sc.entrances[-1].x_back + cfg.vehicle.front_extent + 0.3
    assert after.any() and wf[after][-1] > 0.6 and wr[after][-1] > 0.6


@pytest.mark.slow
@pytest.mark.parametrize("name", ["impassable-1", "impassable-2", "impassable-3"])
def test_scenario2_stops_short(expert, name):
    rows, info, sc = run(expert, name)
    e = sc.entrances[0]
    d_safe = load_nmpc_config("paper").paper["d_safe"]
    assert not any(r["collision"] for r in rows)
    assert min(r["distance_to_entrance"] for r in rows) > d_safe - 0.05
    assert max(r["x"] for r in rows) < e.x_front
    assert info["entrances_passed"] == 0
    arms = np.array([r["arms"] for r in rows])
    assert np.abs(arms[-1] - math.pi / 4).max() < 0.2     # near the X configuration at the end


@pytest.mark.slow
def test_scenario3_rectangular(expert):
    rows, info, sc = run(expert, "rectangular")
    assert info["entrances_passed"] == 2 and not info["collision"]
    assert min(r["clearance"] for r in rows) >= 0.0


def test_rti_converges_to_the_nlp_solution(expert, expert_env):
    """The RTI backend's QPs are the NLP's: iterated to convergence from the same guess, SQP with
    HPIPM reaches IPOPT's solution of the same multiple-shooting problem (short horizon, from a
    state the expert reaches in front of the first entrance, so geometry rows are in play; hard
    geometry rows, as IPOPT's: the default soft rows let a plan trade millimetres of violation)."""
    from morph_gym.nmpc.policy import obs_to_problem

    obs, _ = expert_env.reset(seed=0)
    expert.reset()
    while obs[OBS.start("entrance_offset")] > 0.7:     # fly the expert up to the first wall
        a, _ = expert.predict(obs)
        obs, *_ = expert_env.step(a)
    common = dict(horizon=12, codegen=False)
    rti = NMPCPolicy(expert_env, verbose=False, solver="rti", **common,
                     solver_options={"rti": {"cold_iter": 60, "step_tol": 1e-9, "u0_tol": 0.0,
                                             "iter_budget": 10**6, "tol": 1e-8,
                                             "mode": "robust", "soft": 0.0}})
    ipopt = NMPCPolicy(expert_env, verbose=False, solver="ipopt", **common,
                       solver_options={"ipopt": {"tol": 1e-9, "acceptable_tol": 1e-9,
                                                 "max_iter": 500}})
    x0, ps = obs_to_problem(obs, rti.env_cfg, rti.cfg)
    plan = expert.plan(obs)                 # both start from the expert's plan, cut to 12 steps
    guess = (plan.X[:13].copy(), plan.U[:12].copy(), None)
    r_rti = rti.backend.solve(x0, ps, guess)
    r_ip = ipopt.backend.solve(x0, ps, guess)
    assert r_rti.success and r_ip.success, (r_rti.status, r_ip.status)
    assert r_rti.extra["qp_rows"] > 6 * 12          # some geometry rows were in the QP
    assert np.allclose(r_rti.U, r_ip.U, atol=2e-4)
    assert np.allclose(r_rti.X, r_ip.X, atol=2e-4)


class _Scripted:
    """Climbs forward into scenario 1's first wall (no solver): what the paper runner reports."""

    cfg = types.SimpleNamespace(formulation="scripted")
    backend = types.SimpleNamespace(name="none")
    stats = {"solve_ms_mean": math.nan, "solve_ms_p95": math.nan, "solve_ms_max": math.nan,
             "fallbacks": 0}

    def reset(self):
        self.k = 0

    def reset_stats(self):
        pass

    def predict(self, obs, deterministic=True):
        a = np.zeros(7, np.float32)
        a[A_THRUST] = 0.05
        a[A_PITCH] = 0.6 if self.k < 30 else (-0.6 if self.k < 45 else 0.0)
        self.k += 1
        return a, None


@pytest.mark.parametrize("args,option", [
    (["--random", "-3"], "--random"), (["--random", "0"], "--random"),
    (["--random", "two"], "--random"), (["--random", "2", "--seed", "-1"], "--seed")])
def test_paper_runner_refuses_bad_counts(args, option, monkeypatch, capsys, tmp_path):
    from morph_gym.nmpc import paper

    def untouchable(*a, **k):
        raise AssertionError("the runner ran with a bad option")

    monkeypatch.setattr(paper, "compare_random", untouchable)
    monkeypatch.setattr(paper, "run_scenario", untouchable)
    with pytest.raises(SystemExit) as exc:
        paper.main(args + ["--out", str(tmp_path)])
    assert exc.value.code == 2
    assert f"argument {option}: expected a" in capsys.readouterr().err


def test_paper_runner_random_count_reaches_the_comparison(monkeypatch, tmp_path):
    from morph_gym.nmpc import paper

    seen = {}

    def compare(formulations, episodes, seed, solver=None):
        seen.update(episodes=episodes, seed=seed)
        return []

    monkeypatch.setattr(paper, "compare_random", compare)
    monkeypatch.setattr(paper, "compare_table", lambda rows: "")
    assert paper.main(["--random", "3", "--seed", "7", "--out", str(tmp_path)]) == 0
    assert seen == {"episodes": 3, "seed": 7}
    assert (tmp_path / "random.json").is_file()
    # without --out the runner prints and writes nothing (docs/paper is written only on request)
    written = []
    monkeypatch.setattr(paper, "write_text", lambda *a, **k: written.append(a))
    monkeypatch.setattr(paper, "write_json", lambda *a, **k: written.append(a))
    assert paper.main(["--random", "2"]) == 0 and written == []


@pytest.mark.parametrize("args,option", [
    (["--latency", "--random", "0"], "--random"), (["--latency", "--repeat", "-1"], "--repeat"),
    (["--latency", "--seed", "-2"], "--seed")])
def test_bench_refuses_bad_counts(args, option, capsys):
    from morph_gym.nmpc import bench

    with pytest.raises(SystemExit) as exc:
        bench.main(args)
    assert exc.value.code == 2
    assert f"argument {option}: expected a" in capsys.readouterr().err


def test_paper_runner_flies_on_through_wall_contact():
    """Through the env's sim.terminate_on_collision: false (no private state touched): the run
    goes on after the first wall contact and ends when the vehicle leaves the flight box; the
    summary keeps wall contact and failure apart."""
    from morph_gym.nmpc.paper import run_scenario

    run = run_scenario(_Scripted(), "spherical")
    s, log = run["summary"], run["log"]
    assert s["wall_contact"] and s["failed"] and s["out_of_bounds"] and not s["ground_contact"]
    assert not s["success"]
    first = int(np.argmax(log["collision"] > 0))
    assert s["first_wall_contact"] == pytest.approx(log["t"][first])
    assert not log["collision"][first + 20:first + 25].any()      # flew on, out of the wall
    assert log["t"].size > first + 40
    stopped = run_scenario(_Scripted(), "spherical", through_collisions=False)
    assert stopped["log"]["t"].size == first + 1                 # the env's default: contact ends


@pytest.fixture(scope="module")
def paper_expert(expert_env):
    """paper.yaml's pair (paper formulation, fatrop; compiled once, then cached on disk)."""
    return NMPCPolicy(expert_env, formulation="paper")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["spherical", "rectangular", "impassable-1"])
def test_paper_formulation_does_what_the_paper_claims(paper_expert, name):
    """Flown on through wall contacts (which the honest checker finds: docs/nmpc.md), the paper's
    scheme passes both entrances of scenarios 1 and 3 with the width at each crossing within 5 %
    of the opening (its products are penalties), and stops about d_safe short of the impassable
    entrance, in X."""
    from morph_gym.nmpc.paper import run_scenario

    run = run_scenario(paper_expert, name)
    s = run["summary"]
    assert (s["formulation"], s["solver"]) == ("paper", "fatrop")
    assert not (s["ground_contact"] or s["out_of_bounds"])
    if name == "impassable-1":
        d_safe = paper_expert.cfg.paper["d_safe"]
        assert s["passed"] == 0
        assert abs(s["min_distance_to_entrance"][0] - d_safe) < 0.05
        arms = run["log"]["state"][-1, STATE["arms"]]
        assert np.abs(arms - math.pi / 4).max() < 0.05
    else:
        assert s["passed"] == 2 and not math.isnan(s["time_to_goal"])
        for w, opening in zip(s["width_at_entrance"], s["opening"]):
            assert w <= 1.05 * opening


# What the faithful configuration (paper.yaml, fatrop) measures against the paper's curves
# (docs/paper/summary.md): the targets it meets are asserted as targets, the ones it misses at
# the level measured, so that a regression fails either way.
MISSED_LEVELS = {
    ("spherical", "entrance 1 closest approach error [s]"): 0.45,        # target 0.3
    ("spherical", "r_front RMS [m]"): 0.15,                              # target 0.05
    ("rectangular", "entrance 2 closest approach error [s]"): 0.85,      # target 0.3
    ("rectangular", "r_front RMS [m]"): 0.22,                            # target 0.05
}


@pytest.mark.slow
def test_paper_runner_against_the_paper_curves(tmp_path):
    """``morph-gym paper --formulation paper`` on all five scenarios, its summary compared with
    the targets of morph_gym.nmpc.paper.TARGETS."""
    from morph_gym.nmpc import paper

    assert paper.main(["--formulation", "paper", "--no-figures", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "summary.json").read_text())
    assert [r["scenario"] for r in rows] == list(paper.SCENARIOS)
    missed = set()
    for r in rows:
        assert (r["formulation"], r["solver"]) == ("paper", "fatrop")
        assert not (r["ground_contact"] or r["out_of_bounds"])
        for name, (value, target, met) in paper.paper_targets(r).items():
            level = MISSED_LEVELS.get((r["scenario"], name))
            if level is None:
                assert met, (r["scenario"], name, value, target)
            else:
                assert value <= level, (r["scenario"], name, value, level)
                assert not met, f"{r['scenario']}: {name} meets {target} now: move it out of " \
                                "MISSED_LEVELS and say so in docs/paper/summary.md"
                missed.add((r["scenario"], name))
        if r["scenario"].startswith("impassable"):
            assert r["passed"] == 0
        else:
            assert r["passed"] == 2 and not math.isnan(r["time_to_goal"])
            for w, opening in zip(r["width_at_entrance"], r["opening"]):
                assert w <= 1.05 * opening
    assert missed == set(MISSED_LEVELS)


class _CutShort:
    """A backend whose first solve stops at the time limit with a usable iterate."""

    name, build_seconds, compiled = "panoc", 0.0, False

    def __init__(self, ocp, trajectory: bool):
        self.ocp, self.iterate_is_trajectory, self.guesses = ocp, trajectory, []

    def solve(self, x0, ps, guess):
        self.guesses.append(guess)
        N = self.ocp.N
        U = np.tile(self.ocp.u_ref, (N, 1))
        U[:, 1] = np.linspace(0.0, 0.2, N)           # a recognisable plan
        X = np.tile(x0, (N + 1, 1))
        ok = len(self.guesses) > 1
        return SolveResult(X, U, ok, "Converged" if ok else "MaxTime", 10, 1.0)


@pytest.mark.parametrize("trajectory", [True, False])
def test_a_cut_short_iterate_warm_starts_the_next_solve(no_build, expert_env, trajectory):
    """PANOC's iterate at the time limit is not applied (the step falls back) but, being a
    trajectory of the model, seeds the next solve; another backend's next solve starts from hover."""
    policy = NMPCPolicy(expert_env, formulation="paper", verbose=False)
    policy.backend = backend = _CutShort(policy.ocp, trajectory)
    obs, _ = expert_env.reset(seed=0)
    policy.reset()
    policy.reset_stats()
    a, _ = policy.predict(obs)
    assert policy.stats["fallbacks"] == 1
    obs, *_ = expert_env.step(a)
    policy.predict(obs)
    U = backend.guesses[1][1]
    if trajectory:
        assert np.allclose(U[:-1, 1], np.linspace(0.0, 0.2, policy.N)[1:])   # shifted by one
    else:
        assert np.allclose(U[:, 1], 0.0)                                       # hover


def test_fold_horizon_triggers_when_the_plan_reaches_the_ball(no_build, expert_env):
    """paper.fold_horizon: u_r's arms fold while the warm start comes within d_safe (+ fold_reach)
    of a passable opening's centre, never for an impassable one."""
    policy = NMPCPolicy(expert_env, formulation="paper", verbose=False)
    d_safe, reach = policy.cfg.paper["d_safe"], policy.cfg.paper["fold_reach"]
    o = np.zeros(OBS.dim)
    o[OBS["goal_offset"]] = (2.0, 0.0, 0.0)
    o[OBS["entrance_offset"]] = (1.0, 0.0, 0.0)
    o[OBS["entrance_type"]] = (1.0, 0.0)
    o[OBS.start("wall_thickness")] = 0.1
    X = np.zeros((policy.N + 1, NX))
    for radius, passable in ((0.15, True), (0.10, False)):
        o[OBS["opening_size"]] = (2 * radius, 2 * radius)
        _, ps = obs_to_problem(o, policy.env_cfg, policy.cfg)
        for end, reaches in ((1.0 - d_safe + 0.5 * reach, True), (1.0 - d_safe - 2 * reach, False)):
            X[:, 0] = np.linspace(0.0, end, policy.N + 1)
            assert policy._horizon_reaches_ball(X, ps) == (reaches and passable)
