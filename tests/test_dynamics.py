"""Physics against hand-computed values and a finer reference integration."""

import math

import numpy as np
import pytest

from morph_gym.arms import X_ANGLE, vehicle_widths
from morph_gym.dynamics import rk4, state_derivative


def test_hover_is_an_equilibrium(cfg):
    x = np.array([1.0, -2.0, 1.5, 0, 0, 0, 0, 0])
    xd = state_derivative(x, [cfg.vehicle.gravity, 0.0, 0.0], cfg.vehicle)
    assert np.allclose(xd, 0.0, atol=1e-15)
    assert np.array_equal(rk4(x, [cfg.vehicle.gravity, 0, 0], cfg.vehicle, 0.05), x)


def test_derivative_matches_hand_computation(cfg):
    # phi = 0.1, theta = -0.2, T = 11, v = (1, -0.5, 0.3), commands (0.05, 0.1)
    x = np.array([0, 0, 1, 1.0, -0.5, 0.3, 0.1, -0.2])
    T, pd, td = 11.0, 0.05, 0.1
    xd = state_derivative(x, [T, pd, td], cfg.vehicle)
    ax = math.cos(0.1) * math.sin(-0.2) * T - 0.1 * 1.0
    ay = -math.sin(0.1) * T - 0.1 * -0.5
    az = math.cos(0.1) * math.cos(-0.2) * T - 9.81 - 0.2 * 0.3
    assert xd[:3] == pytest.approx([1.0, -0.5, 0.3])
    assert xd[3:6] == pytest.approx([ax, ay, az], abs=1e-12)
    assert xd[6:] == pytest.approx([(0.05 - 0.1) / 0.5, (0.1 + 0.2) / 0.5], abs=1e-12)


def test_rk4_matches_finer_reference(cfg):
    x = np.array([0, 0, 1, 2.0, -1.0, 0.5, 0.15, -0.1])
    u = [12.0, -0.2, 0.21]
    coarse = rk4(x, u, cfg.vehicle, 0.05)
    fine = x.copy()
    for _ in range(500):
        fine = rk4(fine, u, cfg.vehicle, 0.05 / 500)
    assert np.max(np.abs(coarse - fine)) < 1e-6
    # and it is fourth order: halving the step cuts the error ~16x
    half = rk4(rk4(x, u, cfg.vehicle, 0.025), u, cfg.vehicle, 0.025)
    e1, e2 = np.max(np.abs(coarse - fine)), np.max(np.abs(half - fine))
    assert 8 < e1 / e2 < 32


def test_x_and_h_widths(cfg):
    assert vehicle_widths([X_ANGLE] * 4, cfg.vehicle) == pytest.approx((0.674264, 0.674264),
                                                                        abs=1e-6)
    assert vehicle_widths([math.pi / 2] * 4, cfg.vehicle) == pytest.approx((0.25, 0.25))
    assert cfg.vehicle.x_width == pytest.approx(0.674, abs=5e-4)
    assert cfg.vehicle.min_width == pytest.approx(0.25)


def test_widths_reject_wrong_shape(cfg):
    with pytest.raises(ValueError, match="ths"):
        vehicle_widths([0.1, 0.2], cfg.vehicle)
