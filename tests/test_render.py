"""Rendering: frames of both envs, the polhode geometry, lazy matplotlib, human mode, pickling."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import massprops_env
from massprops_env import render
from massprops_env.core.physics.dynamics import angular_momentum, kinetic_energy, propagate
from massprops_env.core.physics.jet_select import command_to_multidiscrete
from massprops_env.core.physics.safer import COMMAND_NAMES, TABLE2_INERTIA
from massprops_env.render import EpisodeRenderer, energy_ellipsoid, normalized_rates

ROLL, MINUS_ROLL, COAST = (COMMAND_NAMES.index(c) for c in ("+roll", "-roll", "coast"))
FRAME_SHAPE = (
    round(render.FIGSIZE_IN[1] * render.DPI),
    round(render.FIGSIZE_IN[0] * render.DPI),
    3,
)


def _color_pixels(frame: np.ndarray, color: str) -> int:
    """Pixels of exactly ``color`` (solid fills such as the firing bars)."""
    from matplotlib.colors import to_rgb

    rgb = np.round(np.array(to_rgb(color)) * 255).astype(np.uint8)
    return int(np.all(frame == rgb, axis=-1).sum())


def _check_frame(frame) -> None:
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    assert frame.shape == FRAME_SHAPE and frame.shape[0] > 100 and frame.shape[1] > 100
    assert frame.std() > 10.0  # axes, text and data, not a blank canvas


@pytest.fixture
def headless(monkeypatch):
    """No display, whatever machine the tests run on (so no window ever opens)."""
    monkeypatch.setattr(render, "_display_available", lambda: False)


@pytest.fixture
def inertia_env():
    env = gym.make(massprops_env.INERTIA_ENV_ID, render_mode="rgb_array")
    yield env
    env.close()


def test_frames_follow_the_episode(inertia_env):
    env = inertia_env
    env.reset(seed=0)
    reset_frame = env.render()
    _check_frame(reset_frame)
    for _ in range(5):
        env.step(ROLL)
    fired_frame = env.render()
    for _ in range(5):
        env.step(COAST)
    coast_frame = env.render()
    for frame in (fired_frame, coast_frame):
        _check_frame(frame)
    assert not np.array_equal(reset_frame, fired_frame)
    assert not np.array_equal(fired_frame, coast_frame)
    # the +roll firings are solid bars of the "+" colour
    plus = render.PLUS_COLOR
    assert _color_pixels(fired_frame, plus) > _color_pixels(reset_frame, plus) + 50
    env.step(MINUS_ROLL)
    minus_frame = env.render()
    minus = render.MINUS_COLOR
    assert _color_pixels(minus_frame, minus) > _color_pixels(coast_frame, minus) + 10


def test_frames_are_fresh_and_reproducible(inertia_env):
    env = inertia_env
    env.reset(seed=0)
    for action in (ROLL, ROLL, COAST):
        env.step(action)
    first = env.render()
    first[:] = 0  # the caller owns its frame
    again = env.render()
    assert again.std() > 10.0
    # a reused figure (background restored, data redrawn) gives the pixels a new one does
    unwrapped = env.unwrapped
    new = EpisodeRenderer(unwrapped.config, unwrapped.engine.model)
    try:
        fresh = new.draw(unwrapped._history, unwrapped.engine.inertia[0])
    finally:
        new.close()
    np.testing.assert_array_equal(again, fresh)


def test_new_episode_redraws_the_ellipsoid(inertia_env):
    env = inertia_env
    env.reset(seed=0)
    first = env.render()
    env.reset(seed=1)  # another randomized plant: another ellipsoid
    second = env.render()
    assert not np.array_equal(first, second)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.render(), first)


def test_full_env_multidiscrete_renders():
    env = gym.make(massprops_env.FULL_ENV_ID, render_mode="rgb_array", action_mode="multidiscrete")
    try:
        env.reset(seed=0)
        reset_frame = env.render()
        roll_and_x = command_to_multidiscrete("+roll")
        roll_and_x[3] = 1  # +x with it
        for _ in range(3):
            env.step(roll_and_x)
        env.step(np.zeros(6, dtype=np.int64))
        history = env.unwrapped._history
        assert history[1]["fired"] == ("+roll", "+x")
        assert all(record["eps_R"] is not None for record in history)
        frame = env.render()
        _check_frame(frame)
        assert not np.array_equal(frame, reset_frame)
    finally:
        env.close()


def test_render_before_reset_and_with_only_the_reset_record(inertia_env):
    env = inertia_env
    empty = env.unwrapped.render()  # (OrderEnforcing forbids it) no history, zero inertia
    _check_frame(empty)
    env.reset(seed=0)
    reset = env.render()
    _check_frame(reset)
    assert not np.array_equal(empty, reset)  # the ellipsoid and the title


def test_normalized_rates_lie_on_the_energy_ellipsoid():
    rng = np.random.default_rng(0)
    w = np.radians(rng.uniform(-40.0, 40.0, size=(200, 3)))
    w[:5] = np.radians(rng.uniform(-0.5, 0.5, size=(5, 3)))  # |ω| < 1 deg/s
    v = normalized_rates(w, TABLE2_INERTIA)
    slow = np.linalg.norm(w, axis=1) < np.radians(render.MIN_POLHODE_RATE_DEG_S)
    assert slow[:5].all() and not slow[5:].any()
    assert np.isnan(v[slow]).all()
    energy = np.einsum("ki,ij,kj->k", v[~slow], TABLE2_INERTIA, v[~slow])
    np.testing.assert_allclose(energy, 1.0, rtol=1e-12)
    # v is along ω
    np.testing.assert_allclose(np.cross(v[~slow], w[~slow]), 0.0, atol=1e-12)


def test_torque_free_polhode_keeps_the_momentum_ellipsoid():
    """Coasting, T and |H| are constant, so |I v|² = |H|² / (2T) is constant along the path."""
    w0 = np.radians([[20.0, 10.0, 30.0]])
    rates = propagate(w0, TABLE2_INERTIA[None], np.zeros((1, 500, 3)), 0.02)[0]
    v = normalized_rates(rates, TABLE2_INERTIA)
    momentum = np.linalg.norm(angular_momentum(v, TABLE2_INERTIA), axis=1) ** 2
    h0 = angular_momentum(w0[0], TABLE2_INERTIA)
    expected = h0 @ h0 / (2.0 * kinetic_energy(w0[0], TABLE2_INERTIA))
    np.testing.assert_allclose(momentum, expected, rtol=1e-6)
    assert np.ptp(v, axis=0).max() > 0.01  # and the path does move over the ellipsoid


def test_energy_ellipsoid_grid():
    surface = energy_ellipsoid(TABLE2_INERTIA)
    assert surface.shape == (13, 25, 3)
    energy = np.einsum("...i,ij,...j->...", surface, TABLE2_INERTIA, surface)
    np.testing.assert_allclose(energy, 1.0, rtol=1e-12)
    longest = 1.0 / np.sqrt(np.linalg.eigvalsh(TABLE2_INERTIA)[0])
    assert np.linalg.norm(surface, axis=-1).max() == pytest.approx(longest, rel=0.05)
    assert energy_ellipsoid(np.zeros((3, 3))) is None
    assert energy_ellipsoid(np.diag([1.0, 2.0, -1.0])) is None


def test_env_import_does_not_import_matplotlib():
    code = textwrap.dedent(
        f"""
        import sys
        import gymnasium as gym
        import massprops_env.env
        env = gym.make({massprops_env.INERTIA_ENV_ID!r})
        env.reset(seed=0)
        env.step(1)
        env.close()
        assert "matplotlib" not in sys.modules, sorted(m for m in sys.modules if "matplotlib" in m)
        print("ok")
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")


def test_human_mode_headless_is_quiet_and_never_raises(headless):
    env = gym.make(massprops_env.INERTIA_ENV_ID, render_mode="human")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env.reset(seed=0)
            for _ in range(3):
                env.step(ROLL)  # a human-mode env renders every step
            assert env.render() is None
        assert [str(w.message) for w in caught] == []
        assert not env.unwrapped._renderer.can_show  # it stopped drawing frames nobody sees
    finally:
        env.close()


def test_human_mode_with_a_non_interactive_backend_warns():
    """A display variable but an Agg backend (a subprocess: pyplot state stays out of here)."""
    code = textwrap.dedent(
        f"""
        import warnings
        import gymnasium as gym
        import massprops_env
        env = gym.make({massprops_env.INERTIA_ENV_ID!r}, render_mode="human")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            env.reset(seed=0)
            env.step(1)
            env.step(0)
        env.close()
        env.close()
        messages = [str(w.message) for w in caught]
        assert len(messages) == 1 and "not interactive" in messages[0], messages
        print("ok")
        """
    )
    environ = {**os.environ, "DISPLAY": ":99", "MPLBACKEND": "agg"}
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env=environ,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith("ok")


def test_close_twice_and_render_after_close(inertia_env):
    env = inertia_env
    env.reset(seed=0)
    before = env.render()
    env.close()
    env.close()
    np.testing.assert_array_equal(env.render(), before)  # a new figure, the same frame
    renderer = EpisodeRenderer(env.unwrapped.config, env.unwrapped.engine.model)
    renderer.close()  # never drew
    renderer.draw([], np.zeros((3, 3)))
    renderer.close()
    renderer.close()


def test_pickled_env_renders_again(inertia_env):
    env = inertia_env
    env.reset(seed=0)
    for action in (ROLL, ROLL, COAST):
        env.step(action)
    frame = env.render()
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    try:
        assert clone._renderer is None
        np.testing.assert_array_equal(clone.render(), frame)
        env.step(COAST)
        clone.step(COAST)
        np.testing.assert_array_equal(clone.render(), env.render())
    finally:
        clone.close()


@pytest.mark.parametrize("env_id", [massprops_env.INERTIA_ENV_ID, massprops_env.FULL_ENV_ID])
def test_check_env(env_id, headless):
    """Gymnasium's checker passes without warnings (it also tries "human", which has no
    display here and says so only at info level)."""
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
    finally:
        env.close()
    assert [str(w.message) for w in caught] == []
