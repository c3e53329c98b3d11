"""Fitted capsule envelopes (``fit-envelope``) hold every vertex of the collision geometry, and
the batched torch kinematics handle revolute joints about x, y and z (the UR5's)."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import torch

from lpo_planner.cli import main
from lpo_planner.scenarios.catalog import scenario_spec
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.world.envelope import build_sphere_set
from lpo_planner.world.envelope_fit import _shape_points, fit_capsule


def test_a_fitted_capsule_holds_its_points_and_is_tight_on_a_segment():
    rng = np.random.default_rng(4)
    for _ in range(20):
        points = rng.normal(0, 1, (200, 3)) * rng.uniform(0.01, 0.3, 3) + rng.normal(0, 1, 3)
        assert fit_capsule(points).contains(points).all()
    line = np.outer(np.linspace(0, 0.4, 50), [0.0, 0.6, 0.8]) + [0.1, 0.2, 0.3]
    cap = fit_capsule(line)
    assert cap.radius_m < 1e-9 and abs(cap.length_m - 0.4) < 1e-9


def test_the_shipped_ur5_envelope_holds_every_collision_vertex(tmp_path):
    spec = scenario_spec("ur5_orientation").robot
    robot = load_scenario("ur5_orientation").robot
    spheres = build_sphere_set(robot)
    model, data = robot.model, robot.data
    q = robot.random_configurations(np.random.default_rng(5), 3)
    for qi in q:
        pin.forwardKinematics(model, data, qi)
        pin.updateFramePlacements(model, data)
        centres = np.array(
            [data.oMi[int(j)].act(p) for j, p in zip(spheres.joint_ids, spheres.local_m)]
        )
        for obj in robot.geometry.geometryObjects:
            pose = data.oMi[obj.parentJoint] * obj.placement
            points = _shape_points(obj.geometry) @ pose.rotation.T + pose.translation
            gap = np.linalg.norm(points[:, None] - centres[None], axis=-1) - spheres.radii_m
            assert (gap.min(axis=1) <= 1e-9).all(), obj.name  # inside some sphere
    # the committed file is what fit-envelope writes, within its 6 written decimals
    out = tmp_path / "fitted.urdf"
    assert main(["fit-envelope", "--urdf", str(spec.urdf), "--out", str(out)]) == 0
    assert (
        _capsules_of(out.read_text()).keys() == _capsules_of(spec.envelope_urdf.read_text()).keys()
    )
    for link, values in _capsules_of(out.read_text()).items():
        assert np.allclose(values, _capsules_of(spec.envelope_urdf.read_text())[link], atol=2e-6)


def _capsules_of(urdf: str) -> dict[str, list[float]]:
    """Origin xyz, rpy, radius and length of each link's collision cylinder."""
    out = {}
    for link in ET.fromstring(urdf).findall("link"):
        for col in link.findall("collision"):
            o, cyl = col.find("origin"), col.find("geometry/cylinder")
            xyz_rpy = f"{o.get('xyz')} {o.get('rpy')}".split()
            out[link.get("name")] = [
                *map(float, xyz_rpy),
                float(cyl.get("radius")),
                float(cyl.get("length")),
            ]
    return out


def test_torch_kinematics_handle_joints_about_y():
    s = load_scenario("ur5_orientation")
    kinds = {s.robot.model.joints[j].shortname() for j in range(1, s.robot.model.njoints)}
    assert kinds == {"JointModelRY", "JointModelRZ"}
    q = torch.tensor(s.robot.random_configurations(np.random.default_rng(6), 8))
    batched = s.envelope.centres_torch(q).numpy()
    one_by_one = np.stack([s.envelope.centres(qi) for qi in q.numpy()])
    assert np.allclose(batched, one_by_one, atol=1e-12)
    rot, pos = s.envelope.frame_transform_torch(q, "tool0")
    for qi, r, p in zip(q.numpy(), rot.numpy(), pos.numpy()):
        pose = s.robot.frame_pose(qi, "tool0")
        assert np.allclose(r, pose.rotation, atol=1e-12) and np.allclose(p, pose.translation)
