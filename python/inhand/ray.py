"""Ray helpers: actors that each host an inhand vector env (and optionally a policy) and return
numpy rollouts. Needs ``pip install ray`` (not a dependency of the package).

    import ray, inhand.ray as ir
    ray.init(num_cpus=2)
    workers = ir.make_workers(2, task="up@cube", backend="mujoco", num_envs=8,
                              policy="policies/up-cube")
    batches = ir.collect(workers, steps=64)     # one dict of numpy arrays per worker

Worker ``k`` builds its env with ``seed + k`` (override with ``seeds=[...]``), so a worker's
rollout is the one ``inhand.make_vec(..., seed=seed + k)`` gives locally. RLlib's env runners
can instead build the env from a creator: ``ray.tune.register_env("inhand-up", lambda cfg:
inhand.make_vec(**cfg))``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    import ray
except ImportError as e:  # pragma: no cover - depends on the environment
    raise ImportError("inhand.ray needs Ray: pip install ray") from e

from .vector import make_vec
from ._native import Policy

__all__ = ["RolloutWorker", "collect", "make_workers", "rollout"]


def rollout(envs: Any, policy: Policy | None, steps: int, rng: np.random.Generator,
            obs: np.ndarray, start: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """``steps`` steps of ``envs`` from observation ``obs`` (``start``: rows that begin an
    episode) with the policy's mean actions, or uniform random actions without a policy.
    Returns the batch and the observation and start mask to continue from."""
    n = envs.num_envs
    dim = envs.single_observation_space.shape[0]
    out = {
        "obs": np.empty((steps, n, dim), np.float32),
        "actions": np.empty((steps, n) + envs.single_action_space.shape, np.float32),
        "reward": np.empty((steps, n), np.float32),
        "terminated": np.empty((steps, n), bool),
        "truncated": np.empty((steps, n), bool),
        # The observation each step's episode ended on (NaN where it did not end): the value
        # bootstrap of truncated episodes.
        "final_obs": np.full((steps, n, dim), np.nan, np.float32),
        "episode_return": np.zeros((steps, n), np.float64),
        "episode_success": np.zeros((steps, n), bool),
    }
    low, high = envs.single_action_space.low, envs.single_action_space.high
    for t in range(steps):
        if policy is None:
            actions = rng.uniform(low, high, size=(n,) + low.shape).astype(np.float32)
        else:
            actions = policy.act(obs, episode_start=start, low=low, high=high)
        out["obs"][t] = obs
        out["actions"][t] = actions
        obs, reward, terminated, truncated, info = envs.step(actions)
        out["reward"][t], out["terminated"][t], out["truncated"][t] = reward, terminated, truncated
        start = terminated | truncated
        for i in np.flatnonzero(start):
            out["final_obs"][t, i] = info["final_obs"][i]
        if start.any():
            episode = info["final_info"]["episode"]
            out["episode_return"][t] = episode["r"]
            out["episode_success"][t] = episode["success"]
    out["last_obs"] = obs.copy()
    return out, obs, start


@ray.remote
class RolloutWorker:
    """A Ray actor holding one vector env (``inhand.make_vec(**env_kwargs)``) and, with
    ``policy``, a loaded :class:`inhand.Policy`; keeps episodes going across ``sample`` calls."""

    def __init__(self, env_kwargs: dict[str, Any], policy: str | None = None, seed: int = 0):
        self.envs = make_vec(**env_kwargs)
        self.policy = None if policy is None else Policy.load(policy, seed=seed)
        self.rng = np.random.default_rng(seed)
        self.obs, _ = self.envs.reset()
        self.start = np.ones(self.envs.num_envs, dtype=bool)

    def sample(self, steps: int) -> dict[str, np.ndarray]:
        """The next ``steps`` steps as a dict of numpy arrays (``[steps, num_envs, ...]``)."""
        batch, self.obs, self.start = rollout(
            self.envs, self.policy, steps, self.rng, self.obs, self.start
        )
        return batch

    def stats(self) -> dict[str, int]:
        """The env's life-time counters."""
        return self.envs.stats()


def make_workers(num_workers: int, policy: str | None = None, seeds: list[int] | None = None,
                 num_cpus: float = 1, **env_kwargs: Any) -> list[Any]:
    """``num_workers`` :class:`RolloutWorker` actors; worker ``k`` uses seed
    ``seeds[k]`` (default ``env_kwargs["seed"] + k``) and one env thread unless
    ``num_threads`` is given."""
    if num_workers < 1:
        raise ValueError(f"num_workers = {num_workers} must be at least 1")
    base = int(env_kwargs.pop("seed", 0))
    seeds = list(seeds) if seeds is not None else [base + k for k in range(num_workers)]
    if len(seeds) != num_workers:
        raise ValueError(f"{len(seeds)} seeds for {num_workers} workers")
    env_kwargs.setdefault("num_threads", 1)
    return [
        RolloutWorker.options(num_cpus=num_cpus).remote(
            {**env_kwargs, "seed": s}, policy=policy, seed=s
        )
        for s in seeds
    ]


def collect(workers: list[Any], steps: int) -> list[dict[str, np.ndarray]]:
    """One ``sample(steps)`` from every worker, in parallel; the batches in worker order."""
    return ray.get([w.sample.remote(steps) for w in workers])
