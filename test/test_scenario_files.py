"""Scenario files: the shipped three read and build; a broken file is one error line naming the
file, the key and the reason (exit 2 from the command line); user folders add scenarios."""

import numpy as np
import pinocchio as pin
import pytest
import yaml

from lpo_planner.cli import main
from lpo_planner.scenarios import SCENARIO_NAMES
from lpo_planner.scenarios.catalog import (
    SCENARIO_PATH_ENV,
    scenario_files,
    scenario_names,
    scenario_spec,
    shipped_scenarios_dir,
)
from lpo_planner.scenarios.definitions import load_scenario, scenario_from_spec
from lpo_planner.scenarios.spec import ScenarioFileError, read_scenario_file


def _shipped(name: str) -> dict:
    return yaml.safe_load((shipped_scenarios_dir() / f"{name}.yaml").read_text())


def _write(tmp_path, raw: dict, name: str = "mine"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_the_shipped_scenarios_are_the_papers_three_then_the_ur5():
    papers = ("panda_orientation", "panda_dual", "panda_dual_orientation")
    assert SCENARIO_NAMES == (*papers, "ur5_orientation")
    assert [scenario_spec(n).seed_stream for n in SCENARIO_NAMES] == [0, 1, 2, 3]
    shape = {
        n: (load_scenario(n).robot.nq, load_scenario(n).constraint.dim) for n in SCENARIO_NAMES
    }
    assert shape == {
        "panda_orientation": (7, 2),
        "panda_dual": (14, 6),
        "panda_dual_orientation": (14, 8),
        "ur5_orientation": (6, 2),
    }


def _broken(raw: dict, edit) -> dict:
    edit(raw)
    return raw


BROKEN = {
    "unknown top-level key": (lambda r: r.update(colour="red"), "colour", "unknown key"),
    "unknown robot key": (lambda r: r["robot"].update(colour="red"), "robot.colour", "unknown"),
    "missing key": (lambda r: r.pop("grid"), "grid", "missing"),
    "constraint without rows": (lambda r: r.update(constraint=[]), "constraint", "no rows"),
    "unknown constraint type": (
        lambda r: r["constraint"][0].update(type="glue"),
        "constraint[0].type",
        "unknown 'glue'",
    ),
    "vector of the wrong size": (
        lambda r: r["constraint"][0].update(world_axis=[0, 1]),
        "constraint[0].world_axis",
        "3 values",
    ),
    "level without a closed chain": (
        lambda r: r["constraint"].append({"type": "level"}),
        "constraint",
        "closed_chain",
    ),
    "missing URDF": (
        lambda r: r["robot"].update(urdf="nowhere.urdf"),
        "robot.urdf",
        "no such file",
    ),
}


def _refused_in_one_line(tmp_path, cases: dict, case: str, load) -> None:
    """The shipped panda_orientation file with ``cases[case]``'s edit: ``load`` raises one line
    naming the file, the key and the reason."""
    edit, key, reason = cases[case]
    path = _write(tmp_path, _broken(_shipped("panda_orientation"), edit))
    with pytest.raises(ScenarioFileError) as err:
        load(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: ") and reason in message
    assert "\n" not in message


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_file_names_file_key_and_reason(tmp_path, case):
    _refused_in_one_line(tmp_path, BROKEN, case, read_scenario_file)


BUILD_ERRORS = {
    "missing TCP frame": (
        lambda r: r["robot"]["arms"][0].update(tcp_frame="no_such_tcp"),
        "robot.arms[0].tcp_frame",
        "no frame 'no_such_tcp'",
    ),
    "missing planning joint": (
        lambda r: r["robot"]["planning_joints"].__setitem__(6, "panda_joint99"),
        "robot.planning_joints",
        "no joint 'panda_joint99'",
    ),
    "joint neither planned nor locked": (
        lambda r: r["robot"].update(locked_joints={"panda_finger_joint1": 0.03}),
        "robot.locked_joints",
        "panda_finger_joint2",
    ),
    "missing constraint frame": (
        lambda r: r["constraint"][0].update(frame="no_such_frame"),
        "constraint[0]",
        "no frame 'no_such_frame'",
    ),
}


@pytest.mark.parametrize("case", sorted(BUILD_ERRORS))
def test_what_needs_the_urdf_is_checked_when_the_robot_is_built(tmp_path, case):
    _refused_in_one_line(
        tmp_path, BUILD_ERRORS, case, lambda path: scenario_from_spec(read_scenario_file(path))
    )


def test_a_urdf_that_does_not_load(tmp_path):
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    raw = _shipped("panda_orientation")
    raw["robot"]["urdf"] = "broken.urdf"
    path = _write(tmp_path, raw)
    with pytest.raises(ScenarioFileError, match=r"robot\.urdf: broken\.urdf does not load"):
        scenario_from_spec(read_scenario_file(path))


def test_the_command_line_says_one_line_and_exits_2(tmp_path, capsys):
    raw = _shipped("panda_dual")
    raw["robot"]["arms"][1]["tcp_frame"] = "no_such_tcp"
    path = _write(tmp_path, raw)
    assert main(["check-scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"lpo-planner: error: {path}: robot.arms[1].tcp_frame: no frame 'no_such_tcp' in the URDF"
    )
    assert main(["check-scenario", "panda_orientation"]) == 0
    assert "panda_orientation" in capsys.readouterr().out


def test_a_user_folder_adds_a_scenario_and_a_taken_seed_stream_is_refused(tmp_path, monkeypatch):
    raw = _shipped("panda_orientation")
    # the same arm standing 10 cm higher, its names prefixed: the composed-robot path
    raw["robot"]["arms"] = [{"prefix": "p_", "base_xyz_m": [0.0, 0.0, 0.1],
                             "tcp_frame": "panda_hand_tcp"}]  # fmt: skip
    raw["constraint"][0]["frame"] = raw["held_object"]["frame"] = "p_panda_hand_tcp"
    raw["seed_stream"] = 7
    _write(tmp_path, raw, "raised_panda")
    monkeypatch.setenv(SCENARIO_PATH_ENV, str(tmp_path))
    assert scenario_names()[-1] == "raised_panda" and "raised_panda" in scenario_files()
    mine, shipped = load_scenario("raised_panda"), load_scenario("panda_orientation")
    assert mine.robot.joint_names == ["p_" + j for j in shipped.robot.joint_names]
    assert mine.robot.grasp_links == (tuple("p_" + g for g in shipped.robot.grasp_links[0]),)
    q = shipped.robot.random_configurations(np.random.default_rng(3), 5)
    for qi in q:  # the same kinematics, moved up by the base
        lifted = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])) * shipped.robot.ee_poses(qi)[0]
        assert np.allclose(mine.robot.ee_poses(qi)[0].homogeneous, lifted.homogeneous, atol=1e-12)
        assert mine.constraint.residual(qi) == pytest.approx(shipped.constraint.residual(qi))
    raw["seed_stream"] = 1
    _write(tmp_path, raw, "raised_panda")
    with pytest.raises(ScenarioFileError, match=r"seed_stream: 1 is also panda_dual's"):
        scenario_spec("raised_panda")
