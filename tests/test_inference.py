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


@pytest.mark.parametrize("activation", ["tanh", "relu", "elu"])
def test_compiled_forward_matches_numpy_and_torch(activation):
    from morph_gym_baselines.inference import compiler_available

    if not compiler_available():
        pytest.skip("no C compiler")
    torch.manual_seed(0)
    nets = [il.MLP(27, 7, [40, 24], activation) for _ in range(3)]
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
