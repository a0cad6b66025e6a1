"""RLlib: the inhand tasks as RLlib environments (new API stack). Needs ``pip install
"ray[rllib]" torch`` (not dependencies of the package; checked with Ray 2.61.0, which pins
Gymnasium 1.2.2, and PyTorch 2.15).

    from ray.rllib.algorithms.ppo import PPOConfig
    import inhand.rllib

    name = inhand.rllib.register_env("up", objects="cube")   # -> "inhand-up-cube"
    config = (
        PPOConfig()
        .environment(name, env_config={"backend": "mujoco", "seed": 0})
        .env_runners(num_env_runners=2, num_envs_per_env_runner=8)
        .training(train_batch_size_per_learner=4096, minibatch_size=1024, num_epochs=4)
    )
    algo = config.build_algo()
    algo.train()

RLlib's env runners vectorize single environments themselves (``gymnasium.make_vec`` over
the creator, next-step autoreset), so each sub-environment is one :class:`inhand.InhandEnv`
(``gymnasium.make("inhand/Up-v0", ...)``); ``env_config`` takes the keyword arguments of
:func:`inhand.make_vec` except ``num_envs`` (``backend``, ``seed``, ``config`` with dotted task
keys, ``observation_space``, ``preset``). Sub-environment ``k`` of env runner ``w`` gets seed
``seed + 1000·w + k`` so that runners do not replay each other's episodes.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from .registration import IDS

try:
    from ray.tune.registry import register_env as _ray_register_env
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError('inhand.rllib needs RLlib: pip install "ray[rllib]" torch') from e

__all__ = ["make_env", "register_env"]

_TASKS = {task: env_id for env_id, task in IDS.items()}


def make_env(task: str, objects: str, env_config: Any) -> gym.Env:
    """One instance of ``task`` on ``objects`` for an RLlib ``EnvContext`` (or a plain dict)."""
    if task not in _TASKS:
        raise ValueError(f"unknown task {task!r}; known: {sorted(_TASKS)}")
    kwargs = dict(env_config or {})
    if "num_envs" in kwargs:
        raise ValueError("num_envs is RLlib's num_envs_per_env_runner here, not an env_config key")
    worker = int(getattr(env_config, "worker_index", 0) or 0)
    vector = int(getattr(env_config, "vector_index", 0) or 0)
    kwargs["seed"] = int(kwargs.get("seed", 0)) + 1000 * worker + vector
    return gym.make(_TASKS[task], objects=objects, **kwargs)


def register_env(task: str = "up", objects: str = "cube", name: str | None = None) -> str:
    """Registers ``task@objects`` with Ray Tune's registry; returns the name to pass to
    ``AlgorithmConfig.environment``."""
    if task not in _TASKS:
        raise ValueError(f"unknown task {task!r}; known: {sorted(_TASKS)}")
    name = name or f"inhand-{task}-{objects.replace(':', '')}"
    _ray_register_env(name, lambda env_config: make_env(task, objects, env_config))
    return name
