"""The Gymnasium environment (skipped without the `gym` extra)."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from fastslow.gym import ENV_ID, GrizzlyPathEnv  # noqa: E402


def test_check_env_passes():
    env = GrizzlyPathEnv(max_steps=50)
    check_env(env, skip_render_check=True)


def test_registered_and_seeded():
    env = gymnasium.make(ENV_ID, max_steps=30)
    obs1, _ = env.reset(seed=3)
    obs2, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs1, obs2)
    obs3, _ = env.reset(seed=4)
    assert not np.array_equal(obs1, obs3)


def test_constraint_and_reward():
    env = GrizzlyPathEnv(max_steps=200, e_c_max=0.5)
    obs, info = env.reset(seed=0)
    assert obs.shape == (8,) and obs.dtype == np.float32
    violations, total = 0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        # Drive straight: the circle bends away, so the lateral error grows past 0.5 m.
        obs, reward, terminated, truncated, info = env.step(np.array([2.0, 0.0], np.float32))
        assert reward <= 0.0
        total += reward
        violations += info["constraint_violation"]
        assert info["cost"] == float(info["constraint_violation"])
    assert violations > 0
    assert terminated  # left the track (|e_c| > 5 m) before 200 steps
