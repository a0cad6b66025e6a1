"""Scene tools for users' own robots: `inhand.export_scene` and `inhand.compare_engines`, the
CLI's `export` and `compare` (same library code, `inhand::scenes` and `inhand::compare`)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

import inhand
from conftest import REPO, needs_mujoco

FIXTURES = REPO / "assets" / "tests" / "fixtures"


def test_the_built_in_scenes_export_as_mjcf_and_urdf_that_parse():
    for scene in ["up", "down-table", "down-air", "hand"]:
        mjcf = ET.fromstring(inhand.export_scene("mjcf", scene=scene))
        assert mjcf.tag == "mujoco"
        assert len(mjcf.findall(".//joint")) >= 24, scene
    urdf = ET.fromstring(inhand.export_scene("urdf", scene="hand"))
    assert urdf.tag == "robot"
    # 24 hand joints, plus the fixed joint of the forearm to the world.
    assert len([j for j in urdf.findall("joint") if j.get("type") == "revolute"]) == 24


def test_a_urdf_robot_exports_with_its_hulls_written_beside_it(tmp_path):
    out = tmp_path / "robot" / "slider.urdf"
    out.parent.mkdir()
    text = inhand.export_scene(
        "urdf",
        urdf=FIXTURES / "world_slider.urdf",
        package_paths=[FIXTURES / "packages"],
        out=out,
    )
    assert out.read_text() == text
    meshes = [m.get("filename") for m in ET.fromstring(text).iter("mesh")]
    assert meshes, "the fixture's mesh link should become convex-hull OBJ files"
    for mesh in meshes:
        assert (out.parent / mesh).is_file(), mesh
    # Without `out` the hulls have nowhere to go.
    with pytest.raises(ValueError, match="convex-hull"):
        inhand.export_scene("urdf", urdf=FIXTURES / "world_slider.urdf",
                            package_paths=[FIXTURES / "packages"])


def test_bad_scene_arguments_are_value_errors_that_name_them(tmp_path):
    with pytest.raises(ValueError, match="sideways"):
        inhand.export_scene("mjcf", scene="sideways")
    with pytest.raises(ValueError, match="sdf"):
        inhand.export_scene("sdf")
    missing = tmp_path / "no_such_robot.urdf"
    with pytest.raises(ValueError, match="no_such_robot.urdf"):
        inhand.export_scene("mjcf", urdf=missing)
    with pytest.raises(ValueError, match="not both"):
        inhand.export_scene("mjcf", urdf=missing, mjcf=missing)
    with pytest.raises(ValueError, match="only apply to a URDF"):
        inhand.export_scene("mjcf", gains={"elbow": {"kp": 1.0}})
    with pytest.raises(ValueError, match="not a directory"):
        inhand.export_scene("mjcf", urdf=FIXTURES / "arm7.urdf", package_paths=[missing])
    # Gains are checked against the robot's joints and for their sign.
    with pytest.raises(ValueError, match="no_such_joint"):
        inhand.export_scene("mjcf", urdf=FIXTURES / "arm7.urdf",
                            gains={"no_such_joint": {"kp": 10.0}})
    with pytest.raises(ValueError, match="kp"):
        inhand.export_scene("mjcf", urdf=FIXTURES / "arm7.urdf", gains={"elbow": {"kp": -1.0}})


def test_gains_from_a_dict_reach_the_exported_servos():
    text = inhand.export_scene("mjcf", urdf=FIXTURES / "arm7.urdf",
                               gains={"elbow": {"kp": 612.5, "kd": 31.25}})
    elbow = [a for a in ET.fromstring(text).iter("position") if a.get("joint") == "elbow"]
    assert len(elbow) == 1 and float(elbow[0].get("kp")) == 612.5


@needs_mujoco
def test_compare_reports_every_joint_and_body_and_the_engines_agree_on_the_hand(tmp_path):
    series = tmp_path / "dev.csv"
    report = inhand.compare_engines(scene="hand", seconds=1.0, series_csv=series)
    assert sorted(report["backends"]) == ["mujoco", "rapier"]
    assert report["control_steps"] == 60
    assert len(report["joints"]) == 24 and report["bodies"]
    assert all(j["unit"] == "rad" for j in report["joints"])
    # The coupled distal joints have no servo of their own.
    assert sum(j["servo_kp"] is None for j in report["joints"]) == 4
    # Contact-free motion of the hand alone: the engines agree to well under a degree.
    assert max(j["max"] for j in report["joints"]) < 0.01
    assert max(b["max_position_m"] for b in report["bodies"]) < 2e-3
    assert report["table"].startswith(f"{report['backends'][0]} vs {report['backends'][1]}")
    lines = series.read_text().splitlines()
    assert lines[0].startswith("time_s,kind,name,")
    assert len(lines) == 1 + 60 * (24 + 2 * len(report["bodies"]))


@needs_mujoco
def test_compare_runs_a_users_urdf_robot_with_its_gains_file():
    report = inhand.compare_engines(urdf=FIXTURES / "arm7.urdf",
                                    gains=FIXTURES / "arm7_gains.json", seconds=0.5)
    elbow = next(j for j in report["joints"] if j["name"] == "elbow")
    assert elbow["servo_kp"] == 600 and elbow["servo_kd"] == 30


def test_compare_settings_are_checked():
    for bad in [{"seconds": 0.0}, {"seconds": float("nan")}, {"closure": 1.5},
                {"sweep_period_s": -1.0}]:
        with pytest.raises(ValueError):
            inhand.compare_engines(scene="hand", **bad)
