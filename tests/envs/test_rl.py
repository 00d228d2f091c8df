"""The RL example (examples/rl_ppo.py): a short PPO training runs, and is reproducible with a seed.

Skipped when stable-baselines3 (the ``rl`` extra) is not installed.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the RL example needs the rl extra: pip install 'alignlab[rl]'")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rl_ppo.py"


@pytest.fixture(scope="module")
def rl():
    spec = importlib.util.spec_from_file_location("rl_ppo", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["rl_ppo"] = mod
    spec.loader.exec_module(mod)
    return mod


def _params(model) -> np.ndarray:
    return np.concatenate([p.detach().cpu().numpy().ravel() for p in model.policy.parameters()])


@pytest.mark.slow
def test_ppo_smoke_training_is_reproducible(rl):
    kw = {"timesteps": 32, "budget_s": 8.0, "n_steps": 16, "batch_size": 8}
    m1 = rl.train(seed=3, **kw)
    m2 = rl.train(seed=3, **kw)
    m3 = rl.train(seed=4, **kw)
    p1, p2, p3 = _params(m1), _params(m2), _params(m3)
    np.testing.assert_array_equal(p1, p2)           # the same seed: the same policy, bit for bit
    assert not np.array_equal(p1, p3)
    res = rl.evaluate(m1, seeds=[100], budget_s=8.0)
    assert set(res) == {"ppo", "hold still", "cruise straight", "acceleration run"}
    # holding still never gives the INS a heading: the worst score of 180 deg
    assert res["hold still"]["abs_heading_error_deg"] == 180.0 and res["hold still"]["distance_m"] == 0.0
    assert res["cruise straight"]["distance_m"] > 10.0
    for r in res.values():
        assert np.isfinite(r["return"])


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["alignlab/CarAlign-v0", "alignlab/BoatAlign-v0", "alignlab/QuadAlign-v0"])
@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_gymnasium_and_sb3_check_env_for_every_registered_variant(env_id, mode):
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, budget_s=4.0, action_mode=mode)
        assert env.spec.max_episode_steps == 120
        gym_check_env(env.unwrapped, skip_render_check=True)
        env.close()
    sb3_check_env(gym.make(env_id, budget_s=4.0, action_mode=mode).unwrapped, warn=True)
