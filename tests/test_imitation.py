"""Imitation learning: BC, DAgger, checkpoints (the expert datasets: tests/test_dataset.py).

Fast: every test uses the scripted PD expert (``morph_gym_baselines.dataset.ScriptedExpert``) instead of the
NMPC, a handful of episodes and one or two epochs, except the imitation-quality tests which train
for real on a tiny problem and fail when the learner does not imitate.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import morph_gym
from morph_gym_baselines import load_training_config
from morph_gym_baselines import dataset as ds
from morph_gym_baselines import imitation as il
from conftest import mirror_scenario

ROOT = Path(__file__).resolve().parents[1]


def tiny_config(**over):
    cfg = {"expert": "scripted",
           "dataset": {"episodes": 2, "seed": 0},
           "network": {"hidden": [32, 32]},
           "training": {"epochs": 1, "batch_size": 64, "patience": 1},
           "eval": {"episodes": 1, "seed": 9000},
           "dagger": {"iterations": 1, "episodes_per_iteration": 1, "seed": 1000,
                      "epochs_per_iteration": 1}}
    for k, v in over.items():
        if isinstance(v, dict) and k != "env":
            cfg.setdefault(k, {}).update(v)
        else:
            cfg[k] = v
    return cfg


# --- building blocks ----------------------------------------------------------------------------
def test_normalizer_round_trip():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, [0.5, 2.0, 0.0], size=(500, 3)).astype(np.float32)  # last dim constant
    n = il.Normalizer.fit(x)
    z = n.normalize(x)
    np.testing.assert_allclose(z[:, :2].mean(0), 0.0, atol=1e-5)
    np.testing.assert_allclose(z[:, :2].std(0), 1.0, atol=1e-4)
    assert np.isfinite(n.normalize(x + 1.0)).all()             # floored std: no blow-up
    np.testing.assert_allclose(n.denormalize(z), x, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("seed", [3, 8])
def test_mirror_augmentation_is_a_symmetry_of_the_env(seed):
    """Flying the mirrored scenario with mirrored actions gives the mirrored observations."""
    env = gym.make("MorphEntrance-v0")
    obs, info = env.reset(seed=seed)
    twin = gym.make("MorphEntrance-v0", scenario=mirror_scenario(env.unwrapped.scenario.to_dict()))
    mobs, _ = twin.reset(seed=seed)
    rng = np.random.default_rng(seed)
    a = np.zeros(7, np.float32)
    for _ in range(40):
        np.testing.assert_allclose(mobs, il.mirror(obs[None])[0], atol=1e-5)
        a = np.clip(0.8 * a + 0.2 * rng.uniform(-1, 1, 7), -1, 1).astype(np.float32)
        a[3:] = np.abs(a[3:])                         # keep the arms between X and H
        obs, _, term, _, info = env.step(a)
        mobs, _, mterm, _, minfo = twin.step(il.mirror(obs[None] * 0, a[None])[1][0])
        assert term == mterm and info["clearance"] == pytest.approx(minfo["clearance"], abs=1e-6)
        if term:
            break
    o, a = il.mirror(*il.mirror(obs[None], a[None]))           # an involution
    np.testing.assert_array_equal(o[0], obs)


def test_beta_schedule():
    b = {"schedule": "exponential", "start": 0.5, "decay": 0.5}
    assert [il.beta_schedule(i, b, 4) for i in (1, 2, 3)] == [0.5, 0.25, 0.125]
    b = {"schedule": "linear", "start": 1.0, "decay": 0.0}
    assert [il.beta_schedule(i, b, 3) for i in (1, 2, 3)] == [1.0, 0.5, 0.0]


def test_huber_loss_is_quadratic_near_and_linear_far():
    t = il.resolve_config({"training": {"loss": "huber", "huber_delta": 1.0}})["training"]
    pred, target = torch.tensor([0.5, 3.0, -4.0]), torch.zeros(3)
    # 0.5 * 0.5^2 inside delta; delta * (|e| - delta / 2) outside
    assert torch.allclose(il.elementwise_loss(t)(pred, target), torch.tensor([0.125, 2.5, 3.5]))
    mse = il.resolve_config(None)["training"]
    assert torch.allclose(il.elementwise_loss(mse)(pred, target), torch.tensor([0.25, 9.0, 16.0]))


def test_tier_weights_repeat_a_tier_in_the_rollout_cycle():
    assert il.tier_cycle(["standard", "tight", "noisy"], {"tight": 2}) == [
        "standard", "tight", "tight", "noisy"]
    assert il.tier_cycle([None], None) == [None]


def test_near_entrance_weights_follow_the_distance_to_the_next_entrance():
    from morph_gym.layout import OBS, OBS_DIM

    obs = np.zeros((3, OBS_DIM))
    obs[0, OBS["entrance_offset"]] = [0.3, 0.4, 0.0]      # 0.5 m from the centre
    obs[1, OBS["entrance_offset"]] = [5.0, 0.0, 0.0]
    w = il.label_weights(obs, {"gain": 4.0, "length": 0.5})  # row 2: no entrance left
    assert np.allclose(w, [1.0 + 4.0 * np.exp(-1.0), 1.0 + 4.0 * np.exp(-10.0), 1.0])
    assert np.allclose(il.label_weights(obs, {"gain": 0.0, "length": 0.5}), 1.0)


def test_config_is_checked():
    with pytest.raises(ValueError, match="training.lrr"):
        il.resolve_config({"training": {"lrr": 1.0}})
    with pytest.raises(ValueError, match="held-out"):
        il.resolve_config({"dataset": {"seed": 9990, "episodes": 20}})
    with pytest.raises(ValueError, match="action_std_floor"):
        il.resolve_config({"training": {"action_std_floor": 0.0}})
    with pytest.raises(ValueError, match="dagger.keep"):
        il.resolve_config({"dagger": {"keep": "first"}})
    with pytest.raises(ValueError, match="dagger.tier_weights"):
        il.resolve_config({"tiers": ["standard", "tight"], "dagger": {"tier_weights": {"noisy": 2}}})
    with pytest.raises(ValueError, match="dagger.tier_weights"):
        il.resolve_config({"tiers": ["standard", "tight"], "dagger": {"tier_weights": {"tight": 0}}})
    with pytest.raises(ValueError, match="dagger.tier_weights"):
        il.resolve_config({"dagger": {"tier_weights": {"tight": 2}}})      # no tiers
    with pytest.raises(ValueError, match="training.near_entrance"):
        il.resolve_config({"training": {"near_entrance": {"gain": -1.0}}})
    with pytest.raises(ValueError, match="training.loss"):
        il.resolve_config({"training": {"loss": "l1"}})
    with pytest.raises(ValueError, match="training.huber_delta"):
        il.resolve_config({"training": {"loss": "huber", "huber_delta": 0.0}})
    with pytest.raises(ValueError, match="ensemble_last"):
        il.resolve_config({"dagger": {"keep": "best", "ensemble_last": 2}})
    for bad in (0, 2.0, True, "3"):
        with pytest.raises(ValueError, match="network.members"):
            il.resolve_config({"network": {"members": bad}})
    with pytest.raises(ValueError, match="network.members"):
        il.resolve_config({"network": {"members": 2}, "dagger": {"ensemble_last": 2}})
    for name in ("bc", "dagger", "dagger_3x256"):              # the shipped configs are valid
        il.resolve_config(load_training_config(ROOT / f"configs/train/{name}.yaml"))


def test_fallback_hands_control_to_the_expert(env, expert):
    class Crash(il.ImitationPolicy):                           # full thrust, rolled: crashes
        def __init__(self):
            pass

        def reset(self):
            pass

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([1, 1, 0, 0, 0, 0, 0], np.float32), None

    rng = np.random.default_rng(0)             # seed 5: the scripted expert passes it
    _, _, off = il.dagger_rollout(env, Crash(), expert, 5, 0.0, rng, {"enabled": False})
    o, a, on = il.dagger_rollout(env, Crash(), expert, 5, 0.0, rng,
                                 {"enabled": True, "max_deviation": 0.5, "min_clearance": 0.0})
    assert off["fallback_steps"] == 0 and off["collision"]
    assert on["fallback_steps"] == on["steps"] and not on["collision"]
    assert on["queries"] == len(a) == len(o) == on["steps"]     # every visited state labelled


def test_failed_expert_solves_are_not_used_as_labels(env, expert):
    class Flaky:                                   # an expert whose every third solve fails
        def __init__(self):
            self.fallbacks, self.n = 0, 0

        def reset(self):
            pass

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            self.n += 1
            self.fallbacks += self.n % 3 == 0
            return expert.predict(obs)

    rng = np.random.default_rng(0)
    o, a, st = il.dagger_rollout(env, expert, Flaky(), 5, 1.0, rng, {}, drop_failed=True)
    assert st["failed_labels"] == st["queries"] // 3 > 0
    assert len(o) == len(a) == st["queries"] - st["failed_labels"]
    o, a, st = il.dagger_rollout(env, expert, Flaky(), 5, 1.0, rng, {}, drop_failed=False)
    assert len(a) == st["queries"]


# --- training -----------------------------------------------------------------------------------
def test_dagger_snapshot_ensemble_averages_its_members(tmp_path, env, expert):
    """``ensemble_last: 2`` saves the mean of the last two iterates; ``ensemble`` joins saved
    checkpoints the same way and refuses checkpoints of other runs (other normalisation)."""
    cfg = tiny_config(dagger={"iterations": 2, "ensemble_last": 2})
    ckpt = il.train("dagger", cfg, tmp_path / "run", seed=3, expert=expert, progress=False)
    pol = il.load("dagger", ckpt, env)
    assert len(pol.networks) == 2
    obs = np.stack([env.reset(seed=s)[0] for s in range(4)])
    singles = []
    for net in pol.networks:
        one = il.ImitationPolicy(net, pol.obs_norm, pol.act_norm)
        singles.append(one.predict(obs)[0])
        # the fused numpy forward is the torch network's
        with torch.no_grad():
            ref = net(torch.from_numpy(one.features(obs))).numpy()
        np.testing.assert_allclose(singles[-1], np.clip(pol.act_norm.denormalize(ref), -1, 1),
                                   atol=1e-5)
    np.testing.assert_allclose(pol.predict(obs)[0], np.clip(np.mean(singles, axis=0), -1, 1),
                               atol=1e-6)
    joined = il.ensemble([ckpt, ckpt], tmp_path / "two.pt")
    assert len(il.load("dagger", joined, env).networks) == 4
    other = il.train("bc", tiny_config(dataset={"episodes": 3}), tmp_path / "other", seed=0,
                     expert=expert, progress=False)
    with pytest.raises(ValueError, match="differs"):
        il.ensemble([ckpt, other], tmp_path / "bad.pt")


def test_members_are_the_networks_of_seed_seed_plus_one(tmp_path, env, expert):
    """``network.members: 2`` with seed 3 trains the networks that single-network runs with seeds
    3 and 4 train (same data and normalisation), and the policy averages them; with DAgger the
    kept iterate keeps both."""
    ck = torch.load(il.train("bc", tiny_config(network={"members": 2}), tmp_path / "two", seed=3,
                             expert=expert, progress=False), weights_only=True)
    singles = [torch.load(il.train("bc", tiny_config(), tmp_path / str(s), seed=s,
                                   expert=expert, progress=False), weights_only=True)
               for s in (3, 4)]
    assert len(ck["members"]) == 1
    for got, want in ((ck["state_dict"], singles[0]["state_dict"]),
                      (ck["members"][0], singles[1]["state_dict"])):
        assert all(torch.equal(got[k], want[k]) for k in want)
    pol = il.load("bc", tmp_path / "two", env)
    obs = np.stack([env.reset(seed=s)[0] for s in range(3)])
    each = [il.ImitationPolicy(n, pol.obs_norm, pol.act_norm).predict(obs)[0]
            for n in pol.networks]
    np.testing.assert_allclose(pol.predict(obs)[0], np.clip(np.mean(each, axis=0), -1, 1),
                               atol=1e-6)
    cfg = tiny_config(network={"members": 2}, dagger={"iterations": 1, "keep": "best",
                                                      "save_iterates": True})
    assert len(il.load("dagger", il.train("dagger", cfg, tmp_path / "dag", seed=0,
                                          expert=expert, progress=False), env).networks) == 2
    # save_iterates keeps each iteration's policy (iteration 1 here), loadable and joinable
    it1 = tmp_path / "dag" / "iterates" / "dagger_001.pt"
    assert len(il.load("dagger", it1, env).networks) == 2
    assert len(il.load("dagger", il.ensemble([it1, it1], tmp_path / "j.pt"), env).networks) == 4


def test_dagger_continues_from_a_checkpoint(tmp_path, env, expert):
    """``dagger.init`` starts the learner from a saved policy (every member, its normalisation):
    iteration 0 fits nothing and validates that policy; the iterations then train its networks
    further. A checkpoint of another network shape is refused, naming the key."""
    cfg = tiny_config(network={"members": 2})
    first = il.train("bc", cfg, tmp_path / "first", seed=3, expert=expert, progress=False)
    start = torch.load(first, weights_only=True)
    cont = tiny_config(network={"members": 2}, dataset={"episodes": 3},
                       dagger={"init": str(first), "iterations": 1, "save_iterates": True})
    ckpt = il.train("dagger", cont, tmp_path / "cont", seed=0, expert=expert, progress=False)
    result = json.loads((tmp_path / "cont" / "dagger.json").read_text())["result"]
    assert result["iterations"][0]["val_loss"] is None    # no fit: NaN, written as null
    again = il._rates(il._evaluate(il.load("bc", first, env), {None: env}, cont["eval"]))
    assert result["iterations"][0]["collision_rate"] == again["collision_rate"]
    end = torch.load(ckpt, weights_only=True)
    assert torch.equal(end["obs_mean"], start["obs_mean"])      # the checkpoint's normalisation
    assert len(end["members"]) == 1
    assert not torch.equal(end["state_dict"]["net.0.weight"], start["state_dict"]["net.0.weight"])
    with pytest.raises(ValueError, match="dagger.init"):
        il.train("dagger", tiny_config(network={"hidden": [16]}, dagger={"init": str(first)}),
                 tmp_path / "bad", seed=0, expert=expert, progress=False)


def test_dagger_keeps_the_best_validated_iterate(tmp_path, env, expert):
    """``keep: best`` saves the iterate whose validation rollouts score best (a tie: the
    earliest), and its weights are that iterate's: evaluated again, it scores the same."""
    cfg = il.resolve_config(tiny_config(dagger={"iterations": 2, "keep": "best"},
                                        eval={"episodes": 3, "seed": 9000}))
    ckpt = il.train("dagger", cfg, tmp_path, seed=0, expert=expert, progress=False)
    result = json.loads((tmp_path / "dagger.json").read_text())["result"]
    scores = [il.validation_score(r) for r in result["iterations"]]
    assert result["kept_iteration"] == int(np.argmax(scores))
    again = il._rates(il._evaluate(il.load("dagger", ckpt, env), {None: env}, cfg["eval"]))
    assert il.validation_score(again) == pytest.approx(max(scores))
    assert il.validation_score({"success_rate_passable": 0.5, "success_rate_impassable":
                                float("nan"), "collision_rate": 0.25}) == 0.25


def test_bc_one_epoch_then_load_and_predict(tmp_path, env, expert):
    ckpt = il.train("bc", tiny_config(), tmp_path, seed=7, expert=expert, progress=False)
    assert ckpt == tmp_path / "bc.pt" and ckpt.exists()
    saved = json.loads((tmp_path / "bc.json").read_text())
    assert saved["seed"] == 7 and saved["config"]["training"]["epochs"] == 1
    assert saved["config"]["network"]["hidden"] == [32, 32]
    rows = list(csv.DictReader((tmp_path / "learning_curve.csv").open()))
    assert len(rows) == 1 and float(rows[0]["val_loss"]) > 0
    policy = il.load("bc", ckpt, env)
    policy.reset()
    obs, _ = env.reset(seed=0)
    a, state = policy.predict(obs, deterministic=True)
    assert a.shape == (7,) and a.dtype == np.float32 and state is None
    assert np.all(np.abs(a) <= 1)
    batch, _ = policy.predict(np.stack([obs] * 5))
    assert batch.shape == (5, 7)
    np.testing.assert_allclose(batch[0], a, atol=1e-6)
    assert il.load("bc", tmp_path, env).predict(obs)[0].tolist() == a.tolist()   # dir path
    with pytest.raises(ValueError, match="obs"):
        policy.predict(np.zeros(5))


def test_same_seed_same_weights(tmp_path, expert):
    """Recording (and saving) the data, then training from the saved Minari dataset, gives the
    same weights."""
    rec = tiny_config(dataset={"episodes": 2, "seed": 0, "save": "morph/d-v0",
                               "root": str(tmp_path)})
    saved = tiny_config(dataset={"episodes": 2, "id": "morph/d-v0", "root": str(tmp_path)})
    sd = [torch.load(il.train("bc", cfg, tmp_path / str(k), seed=3, expert=expert,
                              progress=False), weights_only=True)["state_dict"]
          for k, cfg in enumerate((rec, saved))]
    assert all(torch.equal(sd[0][k], sd[1][k]) for k in sd[0])


def test_dagger_one_iteration(tmp_path, env, expert):
    ckpt = il.train("dagger", tiny_config(), tmp_path, seed=0, expert=expert, progress=False)
    saved = json.loads((tmp_path / "dagger.json").read_text())
    it = saved["result"]["iterations"]
    assert [r["iteration"] for r in it] == [0, 1]
    assert it[0]["expert_queries"] == saved["result"]["dataset_transitions"]
    assert it[1]["expert_queries"] > it[0]["expert_queries"]
    assert it[1]["dataset_transitions"] == it[1]["expert_queries"]   # every label is a query
    assert it[1]["beta"] == 0.5
    assert (tmp_path / "dagger_success_vs_queries.png").stat().st_size > 1000
    rows = list(csv.DictReader((tmp_path / "dagger_curve.csv").open()))
    assert len(rows) == 2
    assert il.load("dagger", ckpt, env).predict(env.reset(seed=1)[0])[0].shape == (7,)


def test_bc_learns_a_known_expert_to_low_loss():
    """A learner that cannot imitate a smooth known expert fails this test."""
    rng = np.random.default_rng(0)
    W = rng.normal(0, 0.4, size=(7, 27)) / np.sqrt(27)
    obs = rng.normal(0, 1, size=(4000, 27)).astype(np.float32)
    act = np.tanh(obs @ W.T * 2.0).astype(np.float32)          # the "expert"
    ep = np.arange(len(obs)) // 100                             # 40 pseudo-episodes
    torch.manual_seed(0)
    pol = il.ImitationPolicy(il.MLP(27, 7, [64, 64], "tanh"),
                             il.Normalizer.fit(obs), il.Normalizer.fit(act))
    train = {"lr": 3e-3, "weight_decay": 0.0, "batch_size": 128, "epochs": 60,
             "val_fraction": 0.2, "patience": 10}
    fit = il.fit_bc(pol, obs, act, ep, train, seed=0, progress=False)
    test = rng.normal(0, 1, size=(1000, 27)).astype(np.float32)
    err = np.mean((pol.predict(test)[0] - np.tanh(test @ W.T * 2.0)) ** 2)
    baseline = np.mean((act.mean(0) - np.tanh(test @ W.T * 2.0)) ** 2)   # constant predictor
    assert fit["val_loss"] < 0.02                               # standardised units
    assert err < 0.02 * baseline


def _known_expert_fit(ema_decay: float, epochs: int = 3) -> tuple[dict, dict]:
    """A short fit on a smooth known expert: its result and its final weights."""
    rng = np.random.default_rng(0)
    obs = rng.normal(0, 1, size=(2000, 27)).astype(np.float32)
    act = np.tanh(obs @ rng.normal(0, 0.3, size=(27, 7))).astype(np.float32)
    torch.manual_seed(0)
    pol = il.ImitationPolicy(il.MLP(27, 7, [32, 32], "tanh"),
                             il.Normalizer.fit(obs), il.Normalizer.fit(act))
    train = {"lr": 3e-3, "batch_size": 100, "epochs": epochs, "val_fraction": 0.2,
             "patience": 10, "ema_decay": ema_decay}
    fit = il.fit_bc(pol, obs, act, np.arange(len(obs)) // 100, train, seed=0, progress=False)
    return fit, {k: v.clone() for k, v in pol.model.state_dict().items()}


def test_ema_fit_keeps_the_moving_average_of_the_weights():
    """With training.ema_decay the fit keeps an average of the steps' weights: a vanishing decay
    is the plain fit, and a long one stays between the initial and the trained weights."""
    plain_fit, plain = _known_expert_fit(0.0)
    _, tiny = _known_expert_fit(1e-12)
    assert all(torch.allclose(plain[k], tiny[k], atol=1e-6) for k in plain)
    _, none_trained = _known_expert_fit(0.0, epochs=1)
    torch.manual_seed(0)
    init = il.MLP(27, 7, [32, 32], "tanh").state_dict()
    slow_fit, slow = _known_expert_fit(0.999)     # 16 steps per epoch: the average barely moves
    step = sum(float((none_trained[k] - init[k]).norm()) for k in init)
    moved = sum(float((slow[k] - init[k]).norm()) for k in init)
    assert 0.0 < moved < 0.2 * step
    assert slow_fit["val_loss"] > plain_fit["val_loss"]


@pytest.mark.parametrize("bad", [1.0, -0.1, "fast", float("nan"), None])
def test_ema_decay_must_be_in_unit_interval(bad):
    with pytest.raises(ValueError, match="training.ema_decay"):
        il.resolve_config(tiny_config(training={"ema_decay": bad}))


def test_bc_imitates_the_scripted_expert_in_closed_loop(tmp_path):
    """BC on 20 scripted episodes flies like the scripted expert on 20 unseen episodes (easy
    curriculum level 0.3, where plain BC is enough; on the full task it is not, see DAgger)."""
    from morph_gym.evaluate import evaluate

    easy = {"overrides": {"randomization": {"difficulty": 0.3}}}
    env = gym.make("MorphEntrance-v0", **easy)
    expert = ds.ScriptedExpert(env)
    cfg = tiny_config(env=easy, dataset={"episodes": 20, "seed": 0},
                      network={"hidden": [128, 128]},
                      training={"epochs": 40, "batch_size": 256, "patience": 8, "lr": 2e-3})
    ckpt = il.train("bc", cfg, tmp_path, seed=0, expert=expert, progress=False)
    ref, _ = evaluate(expert, 20, 9100, env=env, progress=False)
    got, _ = evaluate(il.load("bc", ckpt, env), 20, 9100, env=env, progress=False)
    assert ref["success_rate_passable"] >= 0.9
    assert got["success_rate_passable"] >= ref["success_rate_passable"] - 0.15
    assert got["collision_rate"] <= ref["collision_rate"] + 0.15


def test_evaluate_cli_loads_imitation_checkpoints(tmp_path, env, expert):
    from morph_gym.evaluate import make_policy

    ckpt = il.train("bc", tiny_config(), tmp_path, seed=0, expert=expert, progress=False)
    pol = make_policy("bc", env, str(ckpt))
    obs = env.reset(seed=0)[0]
    assert pol.predict(obs)[0].shape == (7,)
    np.testing.assert_array_equal(pol.predict(obs)[0], il.load("bc", ckpt, env).predict(obs)[0])


def test_broken_checkpoints_are_refused(tmp_path, env, expert):
    ckpt = il.train("bc", tiny_config(), tmp_path / "run", seed=0, expert=expert, progress=False)
    cut = tmp_path / "cut.pt"
    cut.write_bytes(Path(ckpt).read_bytes()[:500])
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        il.load("bc", cut)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ValueError, match="not a BC/DAgger checkpoint"):
        il.load("bc", other)


def test_all_tier_dagger_pipeline_smoke(tmp_path):
    """DAgger with the NMPC expert on every tier: the rollouts cycle through the tiers, each
    labelled by its own tier's expert, and the validation reports every tier."""
    tiers = sorted(set(morph_gym.TIERS) - set(morph_gym.WALL_TIERS))
    cfg = tiny_config(expert="nmpc", tiers=tiers, dataset={"episodes": 1, "seed": 0},
                      eval={"episodes": 1, "seed": 9000},
                      dagger={"iterations": 1, "episodes_per_iteration": len(tiers)})
    ckpt = il.train("dagger", cfg, tmp_path, seed=0, progress=False)
    result = json.loads((tmp_path / "dagger.json").read_text())["result"]
    assert set(result["expert_stats"]) == set(tiers)          # one expert per tier, each used
    assert all(s["solves"] > 0 for s in result["expert_stats"].values())
    rows = list(csv.DictReader((tmp_path / "dagger_curve.csv").open()))
    for tier in tiers:
        assert f"{tier}_collision_rate" in rows[-1]
    env = gym.make(morph_gym.TIERS["tight"])
    assert il.load("dagger", ckpt, env).predict(env.reset(seed=1)[0])[0].shape == (7,)
    with pytest.raises(ValueError, match="tiers"):
        il.resolve_config(tiny_config(tiers=["standard", "wide"]))
    with pytest.raises(ValueError, match="mix observations"):
        il.resolve_config(tiny_config(tiers=["standard", "irregular"]))


def test_checkpoints_carry_a_content_hash_and_corrupt_weights_are_refused(tmp_path, env):
    """Published students have a content hash that load checks; a NaN weight, or one so large
    that int8 layers would scale it into its whole row, is refused on load naming the file."""
    import shutil

    import torch

    from morph_gym_baselines.imitation import load, with_weights, write_checkpoint

    src = ROOT / "checkpoints" / "dagger" / "dagger.pt"
    assert (src.parent / "dagger.pt.sha256").is_file()
    damaged = tmp_path / "damaged" / "dagger.pt"
    damaged.parent.mkdir()
    shutil.copy(src, damaged)
    shutil.copy(src.parent / "dagger.pt.sha256", damaged.parent / "dagger.pt.sha256")
    raw = bytearray(damaged.read_bytes())
    raw[len(raw) // 2] ^= 0x01
    damaged.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="content hash"):
        load("dagger", damaged, env)
    ck = torch.load(src, map_location="cpu", weights_only=True)
    for bad, why in ((float("nan"), "NaN or inf"), (1e38, "magnitude")):
        sd = {k: v.clone() for k, v in ck["state_dict"].items()}
        first = next(k for k in sd if k.endswith("weight"))
        sd[first][0, 0] = bad
        path = write_checkpoint({**ck, "state_dict": sd}, tmp_path / "bad" / "dagger.pt")
        int8 = with_weights(path, tmp_path / "bad_int8" / "dagger.pt", "int8")
        for p in (path, int8):
            with pytest.raises(ValueError, match=why):
                load("dagger", p, env)
