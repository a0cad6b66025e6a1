"""Gymnasium ids of the inhand tasks (registered when ``inhand`` is imported).

=====================  ==============  ==========================================================
id                     task            notes
=====================  ==============  ==========================================================
``inhand/Up-v0``       ``up``          palm up, reorient to a goal orientation
``inhand/DownTable-v0`` ``down-table``  palm down over a table
``inhand/DownAir-v0``  ``down-air``    palm down in the air; resets from a state bank, read from
                                       ``.inhand-cache/banks/<objects>.bank`` (``inhand bank
                                       seed --objects cube --out .inhand-cache/banks/cube.bank``
                                       writes one) or ``config={"state_bank.path": FILE}``
``inhand/Lift-v0``     ``lift``        palm down, lift the object off the table
=====================  ==============  ==========================================================

Every id takes ``objects`` (``cube``, the default, ``egad:N``, ``daily:N``) and the keyword
arguments of :func:`inhand.make_vec` (``backend``, ``seed``, ``config``,
``observation_space``, ``num_threads``, ``preset``). ``gymnasium.make(id)`` gives one
instance (:class:`inhand.env.InhandEnv`); ``gymnasium.make_vec(id, num_envs=N)`` the native
batched env (:class:`inhand.vector.InhandVectorEnv`, same-step autoreset).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from .env import InhandEnv
from .vector import InhandVectorEnv

#: Gymnasium id → task name (without the object set).
IDS = {
    "inhand/Up-v0": "up",
    "inhand/DownTable-v0": "down-table",
    "inhand/DownAir-v0": "down-air",
    "inhand/Lift-v0": "lift",
}


def _task(kind: str, objects: str) -> str:
    if not isinstance(objects, str):
        raise ValueError(f"objects must be a str such as 'cube' or 'egad:8', got {objects!r}")
    return f"{kind}@{objects}"


def make_single(kind: str, objects: str = "cube", **kwargs: Any) -> InhandEnv:
    """Entry point of ``gymnasium.make``: one instance of task ``kind`` on ``objects``."""
    return InhandEnv(task=_task(kind, objects), **kwargs)


def make_batched(kind: str, num_envs: int = 1, objects: str = "cube", **kwargs: Any) -> InhandVectorEnv:
    """Entry point of ``gymnasium.make_vec``: ``num_envs`` instances of task ``kind``."""
    return InhandVectorEnv(task=_task(kind, objects), num_envs=num_envs, **kwargs)


def _entry(factory: Any, kind: str) -> Any:
    def make(**kwargs: Any) -> Any:
        return factory(kind, **kwargs)

    make.__name__ = f"{factory.__name__}_{kind.replace('-', '_')}"
    return make


def register_all() -> None:
    """Registers every id (idempotent)."""
    for env_id, kind in IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            env_id,
            entry_point=_entry(make_single, kind),
            vector_entry_point=_entry(make_batched, kind),
            # The environment truncates its own episodes (task config
            # `termination.max_episode_steps`, 300 by default): no TimeLimit wrapper.
            max_episode_steps=None,
            disable_env_checker=False,
        )
