"""inhand: Shadow-Hand in-hand reorientation tasks (MuJoCo and Rapier) for Python.

A thin layer over the Rust library: environments are built and stepped in Rust (the same code
as the ``inhand`` CLI, with the GIL released) and handed out as float32 numpy arrays.

* :func:`make_vec` — a ``gymnasium.vector.VectorEnv`` of ``num_envs`` instances (same-step
  autoreset); ``gymnasium.make("inhand/Up-v0")`` and friends (see
  :mod:`inhand.registration`) give single instances.
* :class:`Policy` — ``Policy.load("policies/up-cube")`` runs a checkpoint's actor (with its
  observation normalizer and, for GRU networks, per-environment hidden state).
* :func:`export_scene`, :func:`compare_engines` — the CLI's ``export`` and ``compare`` for the
  built-in scenes and users' own URDF/MJCF robots (see :mod:`inhand.scenes`).
"""

from __future__ import annotations

try:
    from . import _native
except ImportError as error:  # pragma: no cover - depends on how the package was installed
    if "libmujoco" in str(error):
        raise ImportError(
            f"{error}. This build of inhand has the MuJoCo backend and loads libmujoco from the "
            "`mujoco` package of PyPI: install it with `pip install mujoco==3.17.0` (or install "
            "inhand with its extra, `pip install './python[mujoco]'`)."
        ) from error
    raise
from ._native import Policy, compiled_backends
from .env import InhandEnv
from .registration import IDS, register_all
from .scenes import compare_engines, export_scene
from .vector import InhandVectorEnv, make_vec

__version__ = _native.__version__

__all__ = [
    "IDS",
    "InhandEnv",
    "InhandVectorEnv",
    "Policy",
    "compare_engines",
    "compiled_backends",
    "export_scene",
    "make_vec",
]

register_all()
