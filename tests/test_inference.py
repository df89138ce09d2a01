"""The learners' forward pass: numpy and the compiled C kernel agree with torch."""

import numpy as np
import pytest
import torch

from morph_gym_baselines import imitation as il


def test_numpy_forward_matches_torch():
    torch.manual_seed(0)
    model = il.MLP(27, 7, [16, 8], "tanh")
    pol = il.ImitationPolicy(model, il.Normalizer(np.zeros(27), np.ones(27)),
                             il.Normalizer(np.zeros(7), np.full(7, 0.3)))
    x = np.random.default_rng(1).normal(size=(20, 27)).astype(np.float32)
    with torch.no_grad():
        ref = np.clip(model(torch.from_numpy(x)).numpy() * 0.3, -1, 1)
    np.testing.assert_allclose(pol.predict(x)[0], ref, atol=1e-5)


# widths that are no multiple of the vector width take the reference loop; 128, 48 and 144 the
# register-blocked one (blocks of 8, 2 + 1, and 8 + 1 vectors of 16 or 8 floats)
@pytest.mark.parametrize("activation,hidden", [("tanh", [40, 24]), ("relu", [40, 24]),
                                               ("elu", [40, 24]), ("tanh", [128, 48]),
                                               ("tanh", [144, 16])])
def test_compiled_forward_matches_numpy_and_torch(activation, hidden):
    from morph_gym_baselines.inference import compiler_available

    if not compiler_available():
        pytest.skip("no C compiler")
    torch.manual_seed(0)
    nets = [il.MLP(27, 7, hidden, activation) for _ in range(3)]
    rng = np.random.default_rng(2)
    obs_norm = il.Normalizer(rng.normal(size=27), rng.uniform(0.5, 2.0, 27), clip=2.0)
    act_norm = il.Normalizer(np.full(7, 0.1), np.full(7, 4.0))
    pol = il.ImitationPolicy(nets[0], obs_norm, act_norm, ["arms"], members=nets[1:])
    x = rng.normal(0.0, 3.0, size=(200, 27)).astype(np.float32)   # some inputs get clipped
    batch = pol.predict(x)[0]                                    # numpy (batches)
    one = np.stack([pol.predict(o)[0] for o in x])               # compiled (single obs)
    assert pol._fast, "the compiled forward pass was not used"
    np.testing.assert_allclose(one, batch, atol=2e-6)
    with torch.no_grad():
        z = torch.from_numpy(pol.features(x).astype(np.float32))
        ref = np.mean([n(z).numpy() * 4.0 + 0.1 for n in nets], axis=0)
    np.testing.assert_allclose(one, np.clip(ref, -1, 1), atol=2e-5)
    assert np.abs(ref).max() > 1.0                               # the clip was exercised
    bad = x[0].copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        pol.predict(bad)
    pol.compiled = False
    np.testing.assert_allclose(pol.predict(x[0])[0], one[0], atol=2e-6)
    with pytest.raises(ValueError, match="non-finite"):
        pol.predict(bad)


def test_compiled_tanh_is_accurate():
    from morph_gym_baselines.inference import CompiledForward, compiler_available

    if not compiler_available():
        pytest.skip("no C compiler")
    # a 1-1-1 network whose hidden unit is tanh(x) and output the identity of it
    f = CompiledForward([np.ones((1, 1, 1), np.float32), np.ones((1, 1, 1), np.float32)],
                        [np.zeros((1, 1), np.float32), np.zeros((1, 1), np.float32)],
                        np.ones(1, np.float32), np.zeros(1, np.float32), None, "tanh")
    xs = np.linspace(-12.0, 12.0, 4001, dtype=np.float32)
    err = max(abs(float(f(np.array([v], np.float32))[0]) - np.tanh(float(v))) for v in xs)
    assert err < 1e-6
    with pytest.raises(ValueError, match="activation"):
        CompiledForward([np.ones((1, 1, 1))], [np.zeros((1, 1))], np.ones(1), np.zeros(1),
                        None, "sigmoid")


@pytest.mark.parametrize("hidden", [[40, 24], [128, 48]])
def test_int8_weights_agree_between_passes_and_stay_near_the_float_policy(hidden):
    """``weights="int8"``: every weight within half a quantisation step of the float one; the
    compiled and the numpy pass compute the same integer network; its actions stay close to the
    float policy's; unbounded layer inputs are refused."""
    from morph_gym_baselines.inference import compiler_available, quantize_int8

    if not compiler_available():
        pytest.skip("no C compiler")
    torch.manual_seed(0)
    nets = [il.MLP(27, 7, hidden, "tanh") for _ in range(2)]
    rng = np.random.default_rng(3)
    norms = (il.Normalizer(rng.normal(size=27), rng.uniform(0.5, 2.0, 27), clip=3.0),
             il.Normalizer(np.zeros(7), np.full(7, 0.5)))
    ref = il.ImitationPolicy(nets[0], *norms, members=nets[1:])
    pol = il.ImitationPolicy(nets[0], *norms, members=nets[1:], weights="int8")
    w = np.stack([n.net[0].weight.detach().numpy().T for n in nets])
    q = quantize_int8(w, 3.0)
    assert q.q.dtype == np.int8 and np.abs(q.q).max() == 127
    assert np.all(np.abs(q.q * q.scale[:, None, :] - w) <= q.scale[:, None, :] / 2 + 1e-7)
    x = rng.normal(0.0, 2.0, size=(100, 27)).astype(np.float32)
    one = np.stack([pol.predict(o)[0] for o in x])
    assert pol._fast, "the compiled forward pass was not used"
    # the integer sums are exact; an input may round to the neighbouring int16 step when the
    # two passes' tanh differ in the last bit
    np.testing.assert_allclose(one, pol.predict(x)[0], atol=2e-5)
    diff = np.abs(one - ref.predict(x)[0])
    assert 0.0 < diff.max() < 0.02
    with pytest.raises(ValueError, match="weights"):
        il.ImitationPolicy(nets[0], *norms, weights="int4")
    with pytest.raises(ValueError, match="bounded"):
        il.ImitationPolicy(il.MLP(27, 7, hidden, "relu"), *norms, weights="int8")


def test_inference_bench_times_a_checkpoint_along_an_episode(tmp_path, capsys):
    """``python -m morph_gym_baselines.inference CKPT``: one table row per checkpoint with the
    three timings (along an episode, one observation, numpy)."""
    from morph_gym_baselines import inference

    cfg = {"expert": "scripted", "dataset": {"episodes": 2, "seed": 0},
           "network": {"hidden": [16]}, "training": {"epochs": 1, "batch_size": 64},
           "eval": {"episodes": 1, "seed": 9000}}
    il.train("bc", cfg, tmp_path, seed=0, progress=False)
    assert inference.main([str(tmp_path), "--calls", "40"]) == 0
    row = [line for line in capsys.readouterr().out.splitlines() if line.startswith(f"| {tmp_path}")]
    assert len(row) == 1
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    assert cells[1:3] == ["1", "16"] and all(float(c) > 0 for c in cells[3:])


def test_int8_checkpoint_round_trip(tmp_path):
    """``imitation weights CKPT int8 --output F`` saves a checkpoint that loads acting with int8
    weights (its float weights kept: ``float32`` gives the original policy back)."""
    cfg = {"expert": "scripted", "dataset": {"episodes": 2, "seed": 0},
           "network": {"hidden": [32]}, "training": {"epochs": 1, "batch_size": 64},
           "eval": {"episodes": 1, "seed": 9000}}
    ck = il.train("bc", cfg, tmp_path / "f", seed=0, progress=False)
    assert il.main(["weights", str(ck), "int8", "--output", str(tmp_path / "q.pt")]) == 0
    q = il.load("bc", tmp_path / "q.pt")
    back = il.load("bc", il.with_weights(tmp_path / "q.pt", tmp_path / "b.pt", "float32"))
    f = il.load("bc", ck)
    assert (q.weights, back.weights, f.weights) == ("int8", "float32", "float32")
    x = np.random.default_rng(0).normal(size=(30, 27)).astype(np.float32)
    assert np.array_equal(back.predict(x)[0], f.predict(x)[0])
    assert 0.0 < np.abs(q.predict(x)[0] - f.predict(x)[0]).max() < 0.05
    with pytest.raises(ValueError, match="weights"):
        il.with_weights(ck, tmp_path / "x.pt", "fp8")


@pytest.mark.parametrize("weights", ["float32", "int8"])
def test_builds_for_other_vector_widths_give_the_same_actions(weights):
    """The pass built for AVX2 (8 floats a vector, no VNNI) acts exactly as the native build (on
    this machine AVX-512 where it has it): the same sums in the same order, the integer ones
    exact."""
    from pathlib import Path

    from morph_gym_baselines.inference import CompiledForward, compiler_available

    cpu = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    if not compiler_available() or not {"avx2", "fma"} <= set(cpu.split()):
        pytest.skip("needs gcc and an AVX2 + FMA CPU")
    torch.manual_seed(1)
    nets = [il.MLP(27, 7, [128, 48], "tanh") for _ in range(3)]   # 27: an odd integer input
    rng = np.random.default_rng(4)
    pol = il.ImitationPolicy(nets[0], il.Normalizer(rng.normal(size=27), np.ones(27), clip=10.0),
                             il.Normalizer(np.zeros(7), np.full(7, 0.5)), members=nets[1:],
                             weights=weights)
    args = (pol._w, [b[:, 0, :] for b in pol._b], pol._scale, pol._shift, pol._clip, "tanh")
    native = CompiledForward(*args)
    avx2 = CompiledForward(*args, flags=("-O3", "-mavx2", "-mfma"))
    x = rng.normal(0.0, 2.0, size=(50, 27)).astype(np.float32)
    assert np.array_equal(np.stack([native(o) for o in x]), np.stack([avx2(o) for o in x]))
