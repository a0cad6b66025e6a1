"""The batched inhand environment as a ``gymnasium.vector.VectorEnv``.

Everything physical happens in Rust (``inhand._native.HandEnv``, built by the same code as the
``inhand`` CLI); this module only declares the spaces and turns the Rust buffers into
Gymnasium's return values:

* ``metadata["autoreset_mode"]`` is ``AutoresetMode.SAME_STEP``: an instance whose episode ended
  is reset inside the same ``step``. The returned observation is the first one of its next
  episode; the observation the episode ended on is ``infos["final_obs"][i]`` and the info of
  that last step is in ``infos["final_info"]`` (masks ``infos["_final_obs"]``,
  ``infos["_final_info"]``), as ``gymnasium.vector.SyncVectorEnv`` does in that mode. The
  top-level info of a finished instance is that of its reset (``object_id`` only).
* ``terminated`` (success or a fall) and ``truncated`` (time limit, or a physics blow-up that
  cut the episode) are kept apart.
* infos are dicts of per-instance numpy arrays, each with a boolean mask ``_key``:
  ``object_id`` (int64), ``success`` (the goal was reached / the lift held on this step),
  ``fell``, ``rotation_error`` (Δθ in rad; ``height_error`` in m for ``lift``; masked out
  while the object settles and no goal is drawn yet), and in
  ``final_info`` also ``unstable`` and ``episode`` = ``{"r": return, "l": length,
  "success": any goal reached in the episode, "goals_reached": count}``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import gymnasium as gym
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from . import _native

__all__ = ["InhandVectorEnv", "make_vec"]

_SEED_BOUND = 2**63


def _config_json(config: dict[str, Any] | None) -> str:
    if config is None:
        return "{}"
    if not isinstance(config, dict):
        raise ValueError(f"config must be a dict of task keys, got {type(config).__name__}")
    try:
        return json.dumps(config, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"config {config!r} is not JSON-serializable: {e}") from None


def _check_seed(seed: Any, what: str = "seed") -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what} must be a non-negative int, got {seed!r}")
    if not 0 <= int(seed) < 2**64:
        raise ValueError(f"{what} must lie in [0, 2**64), got {seed}")
    return int(seed)


def _masked(num_envs: int, values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    out = np.zeros(num_envs, dtype=values.dtype)
    out[mask] = values[mask]
    return out


class InhandVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` instances of an inhand task, stepped in parallel in Rust.

    Build it with :func:`make_vec` (or ``gymnasium.make_vec("inhand/Up-v0", num_envs=...)``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        task: str = "up@cube",
        backend: str = "rapier",
        num_envs: int = 1,
        seed: int = 0,
        config: dict[str, Any] | None = None,
        observation_space: str | None = "full",
        num_threads: int | None = None,
        preset: str = "default",
    ):
        for name, value in (("task", task), ("backend", backend), ("preset", preset)):
            if not isinstance(value, str):
                raise ValueError(f"{name} must be a str, got {value!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be an int, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs = {num_envs} must be at least 1")
        if num_threads is not None and (
            isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or num_threads < 1
        ):
            raise ValueError(f"num_threads must be a positive int or None, got {num_threads!r}")
        seed = _check_seed(seed)
        self._env = _native.HandEnv(
            task,
            backend,
            int(num_envs),
            seed,
            _config_json(config),
            observation_space,
            None if num_threads is None else int(num_threads),
            preset,
        )
        self._seed = seed
        self._first_reset = True
        self._np_random, self._np_random_seed = seeding.np_random(seed)
        self.num_envs = self._env.num_envs
        self.task = task
        self.backend = backend
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, shape=(self._env.obs_dim,), dtype=np.float32
        )
        self.single_action_space = spaces.Box(
            np.asarray(self._env.action_low, dtype=np.float32),
            np.asarray(self._env.action_high, dtype=np.float32),
            dtype=np.float32,
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._error_key = self._env.error_name
        self._object_ids = np.asarray(self._env.object_ids, dtype=np.int64)
        self._all = np.ones(self.num_envs, dtype=bool)

    # ----------------------------------------------------------------------------------
    # What the environment is
    # ----------------------------------------------------------------------------------

    @property
    def observation_space_name(self) -> str:
        """The observation space the env returns (``full``, ``reduced``, ``full_goal_error`` or
        ``points`` for hand tasks)."""
        return self._env.observation_space

    def voxel_clouds(self) -> list[dict[str, Any]]:
        """What the two cameras see now, per instance, for ``observation_space="points"``
        (whose observation vector is the 24 joint positions and the previous action): one dict
        per instance with ``coords`` (``int32 [voxels, 3]``), ``features`` (``float32
        [voxels, 5]``: ``r, g, b, occupancy, goal``; the goal cloud's voxels have ``goal`` 1)
        and ``voxel_m``. Rendered on first use after each step or reset."""
        return self._env.voxel_clouds()

    @property
    def max_episode_steps(self) -> int:
        """Control steps after which an episode is truncated."""
        return self._env.max_episode_steps

    @property
    def object_labels(self) -> list[str]:
        """Object labels, indexed by the ``object_id`` info."""
        return self._env.object_labels

    @property
    def task_config(self) -> Any:
        """The resolved task configuration (preset plus overrides) as a dict."""
        return json.loads(self._env.config_json)

    def stats(self) -> dict[str, int]:
        """Counters over the life of the environment (episodes, successes, falls, ...)."""
        return self._env.stats()

    # ----------------------------------------------------------------------------------
    # Gymnasium API
    # ----------------------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | list[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every instance, or with ``options={"reset_mask": mask}`` (``bool
        [num_envs]``, Gymnasium's partial reset) only those where ``mask`` is true; the others
        keep their episodes and observations, and the info masks mark the reset rows. ``seed``
        is one base seed (instance ``i`` draws from stream ``i`` of it, so a masked row equals
        that row after a full reset with the same seed); a list must hold the same seed for
        every instance. Without a seed, the first reset uses the constructor's seed and later
        ones draw a fresh base seed from ``np_random``."""
        options = dict(options or {})
        reset_mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; this environment takes only "
                "'reset_mask'"
            )
        if reset_mask is not None:
            reset_mask = np.asarray(reset_mask)
            if reset_mask.dtype != np.bool_ or reset_mask.shape != (self.num_envs,):
                raise ValueError(
                    f"reset_mask must be a bool array of shape ({self.num_envs},), got "
                    f"{reset_mask.dtype} {reset_mask.shape}"
                )
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs or len({s for s in seed}) != 1 or seed[0] is None:
                raise ValueError(
                    f"seed list {seed!r}: give one int (instance i uses stream i of it) or a "
                    f"list of {self.num_envs} equal ints"
                )
            seed = seed[0]
        if seed is not None:
            base = _check_seed(seed)
            super().reset(seed=base)
        elif self._first_reset:
            base = self._seed
        else:
            base = int(self.np_random.integers(0, _SEED_BOUND))
        self._first_reset = False
        if reset_mask is None:
            obs = self._env.reset(base)
            return obs, {"object_id": self._object_ids.copy(), "_object_id": self._all.copy()}
        obs = self._env.reset_masked(base, [bool(m) for m in reset_mask])
        return obs, {"object_id": self._object_ids.copy(), "_object_id": reset_mask.copy()}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One control step of every instance (``actions``: ``[num_envs, action_dim]``,
        clipped to the action space; non-finite values are replaced by zero and counted)."""
        actions = np.asarray(actions, dtype=np.float32)
        if actions.shape != self.action_space.shape:
            raise ValueError(
                f"actions have shape {actions.shape}, expected {self.action_space.shape}"
            )
        obs, rewards, terminated, truncated, final_obs, extras = self._env.step(actions)
        done = terminated | truncated
        running = ~done
        n = self.num_envs
        infos: dict[str, Any] = {
            "object_id": self._object_ids.copy(),
            "_object_id": self._all.copy(),
        }
        step_info = self._step_info(extras)
        any_done = bool(done.any())
        # Gymnasium's layout: a key is present when some instance has it.
        for key, (values, present) in step_info.items():
            rows = running & present if any_done else present.copy()
            if rows.all():
                # Every row has it: the fresh array from Rust is the info (the hot path).
                infos[key] = values
                infos[f"_{key}"] = rows
            elif rows.any():
                infos[key] = _masked(n, values, rows)
                infos[f"_{key}"] = rows
        if any_done:
            final_obs_arr = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs_arr[i] = final_obs[i].copy()
            final_info: dict[str, Any] = {
                "object_id": _masked(n, self._object_ids, done),
                "_object_id": done.copy(),
            }
            for key, (values, present) in step_info.items():
                rows = done & present
                if rows.any():
                    final_info[key] = _masked(n, values, rows)
                    final_info[f"_{key}"] = rows
            if "unstable" in extras:
                final_info["unstable"] = _masked(n, extras["unstable"], done)
                final_info["_unstable"] = done.copy()
            final_info["episode"] = self._episode_info(extras["episodes"], done)
            final_info["_episode"] = done.copy()
            infos["final_obs"] = final_obs_arr
            infos["_final_obs"] = done.copy()
            infos["final_info"] = final_info
            infos["_final_info"] = done.copy()
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Drops the Rust environment (its threads and simulators)."""
        self._env = None

    # ----------------------------------------------------------------------------------

    def _step_info(self, extras: dict[str, Any]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per-step info values with the rows that have them: the error is undefined (NaN
        from Rust) while the object settles before its goal is drawn."""
        if self._error_key is None:
            return {}
        error = extras["error"]
        return {
            "success": (extras["success"], self._all),
            "fell": (extras["fell"], self._all),
            self._error_key: (error, np.isfinite(error)),
        }

    def _episode_info(self, episodes: dict[str, np.ndarray], done: np.ndarray) -> dict[str, Any]:
        n = self.num_envs
        info = {
            "r": np.zeros(n, dtype=np.float64),
            "l": np.zeros(n, dtype=np.int64),
            "success": np.zeros(n, dtype=bool),
            "goals_reached": np.zeros(n, dtype=np.int64),
        }
        idx = episodes["env_index"]
        info["r"][idx] = episodes["return"]
        info["l"][idx] = episodes["length"]
        info["success"][idx] = episodes["success"]
        info["goals_reached"][idx] = episodes["goals_reached"]
        for key in list(info):
            info[f"_{key}"] = done.copy()
        return info


def make_vec(
    task: str = "up@cube",
    backend: str = "rapier",
    num_envs: int = 1,
    seed: int = 0,
    config: dict[str, Any] | None = None,
    observation_space: str | None = "full",
    num_threads: int | None = None,
    preset: str = "default",
) -> InhandVectorEnv:
    """A batched inhand environment as a Gymnasium vector env.

    Args:
        task: ``up``, ``down-table``, ``down-air``, ``lift`` with an optional object set
            (``up@cube``, ``up@egad:8``, ``lift@daily:4``; bare names use ``egad:8``), or
            ``pendulum``. Generated object sets are cached under ``.inhand-cache/objects``
            and ``down-air`` reads its state bank from ``.inhand-cache/banks/<set>.bank``
            (both relative to the working directory; write a bank with ``inhand bank seed``
            or pass ``config={"state_bank.path": FILE}``).
        backend: ``rapier`` or ``mujoco`` (when the package was built with it).
        num_envs: number of instances (instance ``i`` holds object ``i % objects``).
        seed: base seed of the first reset.
        config: task-configuration overrides, dotted keys as ``inhand train --set task.KEY=V``
            (``{"goals.max_angle_rad": 1.0, "randomization": None}``) or nested dicts,
            applied over the preset (in sorted key order, so a section comes before its
            dotted sub-keys); an unknown key is a ``ValueError`` naming it.
        observation_space: ``full`` (teacher state), ``reduced`` (student state) or
            ``full_goal_error`` (``full`` plus the goal error's axis and distance).
        num_threads: worker threads stepping the instances (default: every core).
        preset: ``default`` (the training recipe) or ``paper`` (the paper's tables).
    """
    return InhandVectorEnv(
        task=task,
        backend=backend,
        num_envs=num_envs,
        seed=seed,
        config=config,
        observation_space=observation_space,
        num_threads=num_threads,
        preset=preset,
    )
