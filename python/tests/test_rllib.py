"""RLlib's own PPO (new API stack) trains on an inhand task for a few iterations. Skipped
unless RLlib and PyTorch are installed (``scripts/test_rllib.sh`` makes such a venv)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("ray.rllib")

import ray  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig  # noqa: E402

import inhand.rllib  # noqa: E402


def test_unknown_tasks_and_num_envs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown task"):
        inhand.rllib.register_env("sideways")
    with pytest.raises(ValueError, match="num_envs"):
        inhand.rllib.make_env("up", "cube", {"num_envs": 4})


def test_rllib_ppo_trains_on_the_up_task(backend: str) -> None:
    name = inhand.rllib.register_env("up", objects="cube")
    config = (
        PPOConfig()
        .environment(
            name,
            env_config={"backend": backend, "seed": 3, "config": {"termination.max_episode_steps": 40}},
        )
        .env_runners(num_env_runners=0, num_envs_per_env_runner=2, rollout_fragment_length=64)
        .training(train_batch_size_per_learner=256, minibatch_size=64, num_epochs=2, lr=3e-4)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[64, 64]))
        .debugging(seed=0)
    )
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True)
    algo = config.build_algo()
    try:
        before = [np.copy(w) for w in _weights(algo)]
        sampled = 0
        for _ in range(3):
            result = algo.train()
            sampled = result["env_runners"]["num_env_steps_sampled_lifetime"]
            learner = result["learners"]["default_policy"]
            assert math.isfinite(learner["total_loss"]) and math.isfinite(learner["vf_loss"])
        assert sampled >= 3 * 256
        # Episodes of 40 steps ended (autoreset through RLlib's own vectorization).
        assert math.isfinite(result["env_runners"]["episode_return_mean"])
        after = _weights(algo)
        assert any(not np.array_equal(a, b) for a, b in zip(before, after)), "no update"
    finally:
        algo.stop()
        ray.shutdown()


def _weights(algo) -> list[np.ndarray]:
    state = algo.get_module().get_state()
    return [np.asarray(v) for v in state.values() if hasattr(v, "shape")]
