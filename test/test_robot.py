import numpy as np
import pinocchio as pin
import pytest

from lpo_planner.kinematics.robot import load_dual_panda, ready_configuration
from lpo_planner.scenarios.catalog import scenario_spec


def test_single_arm_model(panda):
    assert panda.nq == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert np.all(panda.lower_rad < panda.upper_rad)
    # fingers are fixed: no prismatic joint left, but finger geometry is still there
    assert any("leftfinger" in g.name for g in panda.geometry.geometryObjects)


def test_dual_arm_order_and_names(dual_panda):
    assert dual_panda.nq == 14
    assert dual_panda.joint_names[:7] == [f"left_panda_joint{i}" for i in range(1, 8)]
    assert dual_panda.joint_names[7:] == [f"right_panda_joint{i}" for i in range(1, 8)]
    assert dual_panda.ee_frames == ["left_panda_hand_tcp", "right_panda_hand_tcp"]


def test_dual_fk_is_single_fk_moved_by_base(panda, dual_panda):
    rng = np.random.default_rng(1)
    for _ in range(20):
        ql, qr = panda.random_configurations(rng, 2)
        left, right = dual_panda.ee_poses(np.concatenate([ql, qr]))
        arms = scenario_spec("panda_dual").robot.arms
        for pose, q, arm in ((left, ql, arms[0]), (right, qr, arms[1])):
            base = pin.SE3(np.eye(3), np.array(arm.base_xyz_m))
            expected = base * panda.ee_poses(q)[0]
            assert np.allclose(pose.homogeneous, expected.homogeneous, atol=1e-12)


def test_ready_pose_hand_height(panda):
    tcp = panda.ee_poses(ready_configuration(panda))[0]
    # the SRDF default pose holds the hand in front of the robot, pointing down
    assert 0.2 < tcp.translation[0] < 0.5 and 0.3 < tcp.translation[2] < 0.7
    assert tcp.rotation[2, 2] < -0.99


@pytest.mark.parametrize(
    "bad", [np.zeros(6), np.zeros((7, 1)), np.array([np.nan] + [0.0] * 6), np.full(7, np.inf)]
)
def test_bad_configuration_is_rejected(panda, bad):
    with pytest.raises(ValueError, match="q"):
        panda.check_configuration(bad)


def test_models_are_independent():
    a, b = load_dual_panda(), load_dual_panda()
    assert a.data is not b.data
