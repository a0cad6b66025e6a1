"""Scene-level tools for users' own robots: the CLI's ``export`` and ``compare``.

* :func:`export_scene` writes a built-in scene or a URDF/MJCF robot as MJCF (to open in
  MuJoCo's viewer) or URDF, as ``inhand export`` does.
* :func:`compare_engines` runs it on both compiled engines under the same scripted
  open/close sweep and reports how far every joint and body drifts apart, as
  ``inhand compare`` does (the package must be built with the ``mujoco`` feature).

A scene is named by ``scene=`` (``"up"``, ``"down-table"``, ``"down-air"``, ``"hand"``), or
given as ``urdf=PATH`` or ``mjcf=PATH``; ``package_paths`` are searched for
``package://PKG/...`` and relative meshes. ``gains`` (URDF only) sets servo gains per joint:
a dict ``{"JOINT": {"kp": N, "kd": N}}`` or the path of a JSON file of that shape.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Sequence, Union

from . import _native

PathLike = Union[str, "os.PathLike[str]"]


def _gains(gains: Union[None, PathLike, Mapping[str, Any]]) -> dict:
    if gains is None:
        return {}
    if isinstance(gains, Mapping):
        return {"gains_json": json.dumps(dict(gains))}
    if isinstance(gains, (str, os.PathLike)):
        return {"gains_file": os.fspath(gains)}
    raise ValueError(f"gains must be a dict or a path, not {type(gains).__name__}")


def _paths(package_paths: Sequence[PathLike]) -> list:
    if isinstance(package_paths, (str, os.PathLike)):
        package_paths = [package_paths]
    return [os.fspath(p) for p in package_paths]


def export_scene(
    format: str = "mjcf",
    *,
    scene: str = "up",
    urdf: Optional[PathLike] = None,
    mjcf: Optional[PathLike] = None,
    package_paths: Sequence[PathLike] = (),
    gains: Union[None, PathLike, Mapping[str, Any]] = None,
    out: Optional[PathLike] = None,
) -> str:
    """Returns the scene as ``format`` (``"mjcf"`` or ``"urdf"``) text; with ``out`` also writes
    it there, URDF convex hulls as OBJ files beside it (required when there are any)."""
    return _native.export_scene(
        format=format,
        scene=scene,
        urdf=None if urdf is None else os.fspath(urdf),
        mjcf=None if mjcf is None else os.fspath(mjcf),
        package_paths=_paths(package_paths),
        out=None if out is None else os.fspath(out),
        **_gains(gains),
    )


def compare_engines(
    *,
    scene: str = "up",
    urdf: Optional[PathLike] = None,
    mjcf: Optional[PathLike] = None,
    package_paths: Sequence[PathLike] = (),
    gains: Union[None, PathLike, Mapping[str, Any]] = None,
    seconds: float = 4.0,
    sweep_period_s: float = 2.0,
    closure: float = 0.6,
    series_csv: Optional[PathLike] = None,
) -> dict:
    """Runs the scene on both engines for ``seconds`` of simulated time under a scripted
    open/close sweep of every servo (period ``sweep_period_s``, closing ``closure`` of each
    target range). Returns ``{"backends", "scene", "control_steps", "seconds", "joints":
    [{"name", "unit", "max", "rms", "servo_kp", "servo_kd"}], "bodies": [{"name",
    "max_position_m", "rms_position_m", "max_rotation_rad"}], "table"}`` (``table`` is what
    ``inhand compare`` prints). ``series_csv`` also writes every step's values there.
    Raises ``ValueError`` for bad arguments (or a build without MuJoCo) and ``RuntimeError``
    when an engine becomes unstable."""
    return _native.compare_engines(
        scene=scene,
        urdf=None if urdf is None else os.fspath(urdf),
        mjcf=None if mjcf is None else os.fspath(mjcf),
        package_paths=_paths(package_paths),
        seconds=float(seconds),
        sweep_period_s=float(sweep_period_s),
        closure=float(closure),
        series_csv=None if series_csv is None else os.fspath(series_csv),
        **_gains(gains),
    )
