"""The registered single-instance ids pass Gymnasium's environment checker; the vector entry
points give the native batched env."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import inhand
from inhand import _native

# Observations are unbounded (velocities, positions): the checker's only complaint.
EXPECTED = ("minimum value is -infinity", "maximum value is infinity")


def checked(env: gym.Env) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    unexpected = [str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED)]
    assert not unexpected, unexpected


@pytest.mark.parametrize("env_id", ["inhand/Up-v0", "inhand/DownTable-v0", "inhand/Lift-v0"])
def test_registered_ids_pass_the_env_checker(env_id: str, backend: str) -> None:
    env = gym.make(env_id, backend=backend)
    checked(env)
    # Through gymnasium.make's own wrappers (passive checker, order enforcing) too.
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert info["object_id"] == 0
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert isinstance(reward, float) and env.observation_space.contains(obs)
        if terminated or truncated:
            assert "episode" in info
            env.reset()
    env.close()


def test_down_air_needs_a_bank_and_runs_from_one(tmp_path) -> None:
    with pytest.raises(ValueError, match="bank"):
        gym.make("inhand/DownAir-v0", config={"state_bank.path": str(tmp_path / "none.bank")})
    bank = tmp_path / "cube.bank"
    assert _native.seed_state_bank(str(bank), objects="cube", states_per_object=2) == 2
    env = gym.make("inhand/DownAir-v0", config={"state_bank.path": str(bank)})
    checked(env)


def test_single_env_episode_ends_with_its_final_observation() -> None:
    env = gym.make("inhand/Up-v0", config={"termination.max_episode_steps": 3})
    env.reset(seed=0)
    for step in range(1, 4):
        obs, _, terminated, truncated, info = env.step(np.zeros(20, dtype=np.float32))
        if terminated or truncated:
            break
    assert truncated or terminated
    assert info["episode"]["l"] == step
    start, start_info = env.reset()
    assert not np.array_equal(start, obs) and start_info == {"object_id": 0}


def test_vector_entry_point_gives_the_native_batched_env() -> None:
    envs = gym.make_vec("inhand/Up-v0", num_envs=3, backend=inhand.compiled_backends()[0])
    assert isinstance(envs.unwrapped, inhand.InhandVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert envs.num_envs == 3 and envs.observation_space.shape == (3, 154)
    assert envs.single_action_space.shape == (20,)
    obs, _ = envs.reset(seed=0)
    obs, *_ = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 154) and obs.dtype == np.float32
    envs.close()
    assert set(inhand.IDS) <= set(gym.registry)
