"""Rendering: the numpy frames, their content, pickling a rendered env, video recording, the vector
env's frames, and the GIF helpers."""

import copy
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.render import COLORS, Renderer, save_animation

ROOT = Path(__file__).resolve().parents[1]


def _paper(name="spherical", **kw):
    return gym.make("MorphEntrancePaper-v0", scenario=name, render_mode="rgb_array", **kw)


def _is(frame, rc, color):
    return tuple(frame[rc]) == tuple(COLORS[color])


def _near(frame, rc, color, r=8):
    patch = frame[max(rc[0] - r, 0):rc[0] + r + 1, max(rc[1] - r, 0):rc[1] + r + 1]
    return bool((patch == np.array(COLORS[color], np.uint8)).all(axis=-1).any())


def test_frame_shape_dtype_and_size_check(cfg):
    env = _paper()
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert Renderer(cfg, size=(300, 400)).draw(env.unwrapped.scenario, env.unwrapped.state,
                                               np.zeros((1, 3))).shape == (300, 400, 3)
    with pytest.raises(ValueError, match="size"):
        Renderer(cfg, size=(100, 100))
    with pytest.raises(ValueError, match="view"):
        Renderer(cfg).pixel("top", 0.0, 0.0)


def test_walls_and_openings_drawn_where_they_are():
    env = _paper("spherical")
    env.reset(seed=0)
    frame = env.render()
    ren = env.unwrapped._renderer
    for e in env.unwrapped.scenario.entrances:
        x = e.center[0]
        for view, lat, half in (("top", 1, 0.5 * e.opening_width), ("side", 2, 0.5 * e.opening_height)):
            c = e.center[lat]
            assert not _is(frame, ren.pixel(view, x, c), "wall")                 # the opening
            assert _is(frame, ren.pixel(view, x, c + half + 0.2), "wall")        # the slab
            assert _is(frame, ren.pixel(view, x, c - half - 0.2), "wall")
            assert not _is(frame, ren.pixel(view, x - 0.3, c + half + 0.2), "wall")   # in front
    # the front view of the next (first) wall: a round hole, wall at the corners of its box
    e = env.unwrapped.scenario.entrances[0]
    r = e.radius
    y, z = e.center[1], e.center[2]
    assert not _is(frame, ren.pixel("front", y, z), "wall")
    assert not _is(frame, ren.pixel("front", y + 0.9 * r, z), "wall")
    assert _is(frame, ren.pixel("front", y + 0.8 * r, z + 0.8 * r), "wall")   # outside the circle


def test_rectangle_opening_in_front_view():
    env = _paper("rectangular")
    env.reset(seed=0)
    frame = env.render()
    ren = env.unwrapped._renderer
    e = env.unwrapped.scenario.entrances[0]
    y, z, hw, hh = e.center[1], e.center[2], 0.5 * e.width, 0.5 * e.height
    assert not _is(frame, ren.pixel("front", y + 0.9 * hw, z + 0.9 * hh), "wall")   # a corner
    assert _is(frame, ren.pixel("front", y + hw + 0.05, z), "wall")
    assert _is(frame, ren.pixel("front", y, z + hh + 0.05), "wall")


def test_polygon_and_tilted_walls_drawn_where_they_are():
    """A yawed L opening: the top view shows the slanted slab's section (solid at its centre's
    height beside the L, free in front of it along the normal), the front view the L's foot and
    its notch where the line of sight along x meets the wall's mid-plane."""
    sc = {"start": [0.0, 0.0, 1.0], "goals": [[4.0, 0.0, 1.0]], "entrances": [
        {"type": "polygon", "center": [2.0, 0.0, 1.0], "thickness": 0.1,
         "orientation": {"yaw": 0.5},
         "vertices": [[-0.16, -0.3], [0.5, -0.3], [0.5, -0.12], [0.16, -0.12], [0.16, 0.5],
                      [-0.16, 0.5]]}]}
    env = gym.make("MorphEntrance-v0", scenario=sc, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    ren = env.unwrapped._renderer
    e = env.unwrapped.scenario.entrances[0]
    n, u = e.normal, e.frame[:, 1]
    # positions about the centre the L was given about (its entrance is re-centred on its box)
    at = lambda eta, xi=0.0: np.array([2.0, 0.0, 1.0]) + eta * u + xi * n    # noqa: E731
    # top view at z = 1.0 (the column spans eta in [-0.16, 0.16] there)
    for eta, solid in ((0.0, False), (0.6, True), (-0.6, True)):
        q = at(eta)
        assert _is(frame, ren.pixel("top", q[0], q[1]), "wall") == solid, eta
    q = at(0.6, xi=-0.25)
    assert not _is(frame, ren.pixel("top", q[0], q[1]), "wall")               # in front
    # front view: the line along x through a point of the mid-plane meets it there
    for eta, zeta, hole in ((0.0, 0.3, True), (0.35, -0.2, True), (0.35, 0.1, False),
                            (-0.3, -0.2, False)):
        q = at(eta) + zeta * e.frame[:, 2]
        assert _is(frame, ren.pixel("front", q[1], q[2]), "wall") != hole, (eta, zeta)


def test_frame_follows_the_vehicle():
    env = _paper("spherical")
    env.reset(seed=0)
    first = env.render()
    ren = env.unwrapped._renderer
    p0 = env.unwrapped.state[:3]
    assert _near(first, ren.pixel("top", p0[0], p0[1]), "body")
    assert _near(first, ren.pixel("side", p0[0], p0[2]), "body")
    seen = []
    for _ in range(15):
        env.step(np.array([0.4, 0, 0.5, 1, 1, 1, 1], np.float32))   # climb, forward, arms to H
        seen.append(env.unwrapped.state[:3])
    frame = env.render()
    p1 = env.unwrapped.state[:3]
    assert np.linalg.norm(p1 - p0) > 0.8
    assert not np.array_equal(first, frame)
    assert _near(frame, ren.pixel("side", p1[0], p1[2]), "body")
    assert not _near(frame, ren.pixel("side", p0[0], p0[2]), "body")
    assert _near(frame, ren.pixel("side", seen[5][0], seen[5][2]), "path", r=2)


def test_collision_turns_the_border_red():
    env = _paper("rectangular")
    env.reset(seed=0)
    assert _is(env.render(), (0, 0), "background")
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.array([0, 0, 0.3, 0, 0, 0, 0], np.float32))
        if term or trunc:
            break
    assert info["collision"]
    assert _is(env.render(), (0, 0), "failure")


def test_rendered_env_pickles_and_copies_and_steps_identically():
    env = gym.make("MorphEntrance-v0", render_mode="rgb_array")
    env.reset(seed=3)
    acts = np.random.default_rng(0).uniform(-0.3, 0.3, (30, 7)).astype(np.float32)
    for a in acts[:3]:
        env.step(a)
    env.render()
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for a in acts[3:]:
        ref = env.step(a)
        for other in copies:
            out = other.step(a)
            np.testing.assert_array_equal(out[0], ref[0])
            assert out[1:] == ref[1:]
        if ref[2] or ref[3]:
            break
    frame = env.render()
    for other in copies:
        np.testing.assert_array_equal(other.render(), frame)


def test_record_video_writes_mp4(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("MorphEntrance-v0", render_mode="rgb_array"), str(tmp_path / "v"),
                      episode_trigger=lambda ep: True, disable_logger=True)
    env.reset(seed=0)
    for _ in range(20):
        _, _, term, trunc, _ = env.step(np.zeros(7, np.float32))
        if term or trunc:
            break
    env.close()
    videos = list((tmp_path / "v").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_vector_env_render_and_trail():
    vec = gym.make_vec("MorphEntrance-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       render_mode="rgb_array")
    vec.reset(seed=0)
    first = vec.render()
    assert first.shape == (480, 640, 3) and first.dtype == np.uint8
    for _ in range(4):
        vec.step(np.tile(np.array([0.3, 0, 0.3, 0, 0, 0, 0], np.float32), (3, 1)))
        frame = vec.render()
    assert not np.array_equal(first, frame)
    ren = vec.unwrapped._renderer
    assert len(ren._trail) == 5
    copied = copy.deepcopy(vec)
    np.testing.assert_array_equal(copied.render(), vec.render())
    vec.reset(seed=1)
    vec.render()
    assert len(ren._trail) == 1
    vec.close()


def test_core_render_imports_no_matplotlib():
    code = ("import sys, gymnasium as gym, morph_gym\n"
            "env = gym.make('MorphEntrance-v0', render_mode='rgb_array')\n"
            "env.reset(seed=0); env.step(env.action_space.sample()); env.render(); env.close()\n"
            "assert 'matplotlib' not in sys.modules and 'pygame' not in sys.modules\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=300)


def test_save_animation_and_record_episode(tmp_path):
    env = _paper("spherical")
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(3):
        env.step(env.action_space.sample())
        frames.append(env.render())
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3 and frames[0].dtype == np.uint8
    assert save_animation(frames, tmp_path / "ep.gif").stat().st_size > 0
    from morph_gym.evaluate import RandomPolicy
    from morph_gym.render import record_episode
    out = record_episode(env, RandomPolicy(env.action_space), tmp_path / "rec.gif", seed=1,
                         every=5, max_steps=20)
    assert out.stat().st_size > 0
    with pytest.raises(ValueError, match="frames"):
        save_animation([], tmp_path / "x.gif")
    env.close()


def test_plot_scenario_still_draws_on_matplotlib(tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from morph_gym.render import plot_scenario
    env = _paper("rectangular")
    env.reset(seed=0)
    fig, (a, b) = plt.subplots(2, 1)
    plot_scenario(a, b, env.unwrapped.scenario, env.unwrapped.cfg, np.zeros((2, 3)),
                  env.unwrapped.state)
    fig.savefig(tmp_path / "s.png")
    plt.close(fig)
    assert (tmp_path / "s.png").stat().st_size > 0
