"""The package as a user installs it: `pip install ./python` (scripts/test_python.sh), a wheel
in site-packages that needs no checkout, loading libmujoco from the `mujoco` package of PyPI
when it was built with the MuJoCo backend (python/build.rs)."""

from __future__ import annotations

import importlib.util
import os
import sysconfig
from pathlib import Path

import pytest

import inhand
from conftest import REPO

installed = pytest.mark.skipif(
    os.environ.get("INHAND_TEST_INSTALLED") != "1",
    reason="run by scripts/test_python.sh against the pip-installed package",
)


@installed
def test_the_package_is_the_installed_wheel_not_the_source_tree():
    module = Path(inhand.__file__).resolve()
    site = Path(sysconfig.get_paths()["platlib"]).resolve()
    assert site in module.parents, f"inhand imported from {module}, not from {site}"
    assert REPO / "python" not in module.parents, f"inhand imported from the source tree: {module}"


@installed
def test_mujoco_is_compiled_in_when_the_script_built_it():
    expected = os.environ.get("INHAND_TEST_EXPECT_MUJOCO") == "1"
    assert ("mujoco" in inhand.compiled_backends()) == expected


@installed
def test_libmujoco_is_loaded_from_the_pypi_package_not_the_checkout():
    if "mujoco" not in inhand.compiled_backends():
        pytest.skip("built without the MuJoCo backend")
    # Where the `mujoco` extra put it, found without importing it (which would map its own).
    spec = importlib.util.find_spec("mujoco")
    assert spec is not None and spec.origin, "the `mujoco` extra is not installed"
    package_dir = Path(spec.origin).resolve().parent
    maps = Path("/proc/self/maps")
    if not maps.exists():
        pytest.skip("needs /proc (Linux)")
    loaded = {line.split()[-1] for line in maps.read_text().splitlines() if "libmujoco" in line}
    assert loaded, "libmujoco is not mapped"
    for path in loaded:
        assert Path(path).resolve().parent == package_dir, (
            f"libmujoco came from {path}, not from the mujoco package at {package_dir}"
        )
