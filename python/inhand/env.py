"""One inhand instance as a plain ``gymnasium.Env`` (what ``gymnasium.make("inhand/Up-v0")``
returns): a one-instance :class:`~inhand.vector.InhandVectorEnv` underneath, with the classic
single-environment contract (the episode's last observation is returned by ``step``, the
caller calls ``reset``)."""

from __future__ import annotations

from typing import Any

import numpy as np
import gymnasium as gym

from .vector import InhandVectorEnv

__all__ = ["InhandEnv"]


def _row(info: dict[str, Any]) -> dict[str, Any]:
    """Instance 0 of a vector info dict, without the masks (nested dicts too)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        if mask is not None and not bool(mask[0]):
            continue
        if isinstance(value, dict):
            out[key] = _row(value)
        else:
            item = value[0]
            out[key] = item.item() if isinstance(item, np.generic) else item
    return out


class InhandEnv(gym.Env):
    """A single inhand task instance (``task`` as for :func:`inhand.make_vec`, e.g.
    ``up@cube``); every other argument is :func:`inhand.make_vec`'s."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: str = "up@cube",
        backend: str = "rapier",
        seed: int = 0,
        config: dict[str, Any] | None = None,
        observation_space: str | None = "full",
        num_threads: int | None = 1,
        preset: str = "default",
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (no rendering)")
        self.render_mode = None
        self._vec = InhandVectorEnv(
            task=task,
            backend=backend,
            num_envs=1,
            seed=seed,
            config=config,
            observation_space=observation_space,
            num_threads=num_threads,
            preset=preset,
        )
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space
        # Observation and info of the episode the vector env already started (same-step
        # autoreset) after the last one ended; returned by the next unseeded `reset`.
        self._pending: tuple[np.ndarray, dict[str, Any]] | None = None

    @property
    def vector_env(self) -> InhandVectorEnv:
        """The one-instance vector environment underneath."""
        return self._vec

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode: with a seed, a fresh seeded reset; without one, the episode the
        environment started when the last one ended (or a reset from the env's stream)."""
        super().reset(seed=seed)
        if seed is None and not options and self._pending is not None:
            obs, info = self._pending
        else:
            obs, info = self._vec.reset(seed=seed, options=options)
            obs, info = obs[0], _row(info)
        self._pending = None
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step; at the episode's end returns its final observation and info."""
        action = np.asarray(action, dtype=np.float32)
        if action.shape != self.action_space.shape:
            raise ValueError(
                f"action has shape {action.shape}, expected {self.action_space.shape}"
            )
        obs, reward, terminated, truncated, infos = self._vec.step(action[None, :])
        term, trunc = bool(terminated[0]), bool(truncated[0])
        if term or trunc:
            reset_info = {k: v for k, v in infos.items() if "final_" not in k}
            self._pending = (obs[0], _row(reset_info))
            return infos["final_obs"][0], float(reward[0]), term, trunc, _row(infos["final_info"])
        self._pending = None
        return obs[0], float(reward[0]), term, trunc, _row(infos)

    def voxel_cloud(self) -> dict[str, Any]:
        """What the cameras see now (``observation_space="points"``), as
        :meth:`InhandVectorEnv.voxel_clouds` gives it for the one instance."""
        return self._vec.voxel_clouds()[0]

    def close(self) -> None:
        """Drops the Rust environment."""
        self._vec.close()
