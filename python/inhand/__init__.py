"""inhand: Shadow-Hand in-hand reorientation tasks (MuJoCo and Rapier) for Python.

A thin layer over the Rust library: environments are built and stepped in Rust (the same code
as the ``inhand`` CLI, with the GIL released) and handed out as float32 numpy arrays.

* :func:`make_vec` — a ``gymnasium.vector.VectorEnv`` of ``num_envs`` instances (same-step
  autoreset); ``gymnasium.make("inhand/Up-v0")`` and friends (see
  :mod:`inhand.registration`) give single instances.
* :class:`Policy` — ``Policy.load("policies/up-cube-z")`` runs a checkpoint's actor (with its
  observation normalizer and, for GRU networks, per-environment hidden state).
"""

from __future__ import annotations

from . import _native
from ._native import Policy, compiled_backends
from .env import InhandEnv
from .registration import IDS, register_all
from .vector import InhandVectorEnv, make_vec

__version__ = _native.__version__

__all__ = [
    "IDS",
    "InhandEnv",
    "InhandVectorEnv",
    "Policy",
    "compiled_backends",
    "make_vec",
]

register_all()
