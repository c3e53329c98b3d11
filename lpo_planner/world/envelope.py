"""Sphere envelope of the robot (and attached objects) and batched forward kinematics in torch.

The envelope covers every capsule of the robot's envelope URDF (for the Panda
``panda_collision.urdf``; for other robots fitted by ``envelope_fit``: a cylinder plus a
hemisphere at each end) with spheres on the capsule axis: n spheres spaced s apart with radius
sqrt(r^2 + (s/2)^2) cover the capsule of radius r exactly (the circle where two neighbouring
spheres meet has radius r). The paper's distance labels are min over spheres of
(SDF(centre) - radius) (paper section V-B, Fig. 5), computed in ``lpo_planner.world.sdf``.

Two implementations of the sphere centres cross-check each other: Pinocchio, one
configuration at a time (``centres``), and a batched, differentiable torch chain
(``centres_torch``) for networks and labels.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import torch

from lpo_planner.kinematics.robot import RobotModel

if TYPE_CHECKING:  # the scenario holds an envelope: no import at run time
    from lpo_planner.scenarios.definitions import Scenario


@dataclass(frozen=True)
class SphereSet:
    """Spheres rigidly attached to robot joints.

    Attributes:
        joint_ids: Pinocchio joint index of each sphere (0 = the fixed world), shape (S,).
        local_m: sphere centres in their joint's frame, shape (S, 3), metres.
        radii_m: sphere radii, shape (S,), metres.
        links: name of the link each sphere covers, length S.
    """

    joint_ids: np.ndarray
    local_m: np.ndarray
    radii_m: np.ndarray
    links: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.radii_m)


def _origin(el: ET.Element | None) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in el.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def capsule_spheres(
    length_m: float, radius_m: float, spacing_m: float
) -> tuple[np.ndarray, float]:
    """Sphere centres along z in [-L/2, L/2] and the common radius covering the capsule.

    Returns:
        z positions, shape (n,), and the inflated radius sqrt(r^2 + (s/2)^2) in metres, where
        s = L / (n - 1) <= min(spacing_m, r).
    """
    step = min(spacing_m, radius_m)
    n = max(2, int(np.ceil(length_m / step)) + 1)
    s = length_m / (n - 1)
    return np.linspace(-length_m / 2, length_m / 2, n), float(np.hypot(radius_m, s / 2))


def build_sphere_set(robot: RobotModel, spacing_m: float = 0.05) -> SphereSet:
    """Spheres covering every capsule of the robot's collision-primitive URDF."""
    root = ET.fromstring(robot.collision_urdf)
    model = robot.model
    joint_ids, local, radii, links = [], [], [], []
    for link in root.findall("link"):
        name = link.get("name")
        if not model.existFrame(name):
            continue
        frame = model.frames[model.getFrameId(name)]
        for col in link.findall("collision"):
            cyl = col.find("geometry/cylinder")
            if (
                cyl is None
            ):  # end-cap spheres belong to their cylinder; boxes (the base) never move
                continue
            zs, r = capsule_spheres(float(cyl.get("length")), float(cyl.get("radius")), spacing_m)
            placement = frame.placement * _origin(col.find("origin"))
            for z in zs:
                local.append(placement.act(np.array([0.0, 0.0, z])))
                radii.append(r)
                joint_ids.append(frame.parentJoint)
                links.append(name)
    return SphereSet(np.array(joint_ids), np.array(local), np.array(radii), tuple(links))


def box_sphere_grid(size_m: np.ndarray, nx: int = 6, ny: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering thin boxes (a tray), for a batch of box sizes.

    A fixed nx x ny grid of spheres in the box's mid-plane; each covers its cell of the box:
    radius = half the cell diagonal including the thickness.

    Args:
        size_m: box edge lengths (x, y, thickness z), shape (B, 3) or (3,).

    Returns:
        centres in the box frame, shape (B, nx*ny, 3), and radii, shape (B, nx*ny).
    """
    size = np.atleast_2d(np.asarray(size_m, dtype=float))
    u = (np.arange(nx) + 0.5) / nx - 0.5
    v = (np.arange(ny) + 0.5) / ny - 0.5
    gu, gv = np.meshgrid(u, v, indexing="ij")
    grid = np.stack([gu.ravel(), gv.ravel(), np.zeros(nx * ny)], axis=1)  # (K, 3) in unit box
    centres = grid[None] * size[:, None, :]
    radius = 0.5 * np.sqrt((size[:, 0] / nx) ** 2 + (size[:, 1] / ny) ** 2 + size[:, 2] ** 2)
    return centres, np.repeat(radius[:, None], nx * ny, axis=1)


def cylinder_spheres(radius_m: float, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering a cylinder whose axis is local z: centres (K, 3) and radii (K,)."""
    zs, r = capsule_spheres(length_m, radius_m, radius_m)
    centres = np.stack([np.zeros_like(zs), np.zeros_like(zs), zs], axis=1)
    return centres, np.full(len(zs), r)


_AXIS_OF_JOINT = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


def _axis_rotations(cos: torch.Tensor, sin: torch.Tensor, axis: int) -> torch.Tensor:
    """Rotations about one coordinate axis for every joint angle, (B, nq) -> (B, nq, 3, 3)."""
    zero, one = torch.zeros_like(cos), torch.ones_like(cos)
    rows = {
        0: [one, zero, zero, zero, cos, -sin, zero, sin, cos],
        1: [cos, zero, sin, zero, one, zero, -sin, zero, cos],
        2: [cos, -sin, zero, sin, cos, zero, zero, zero, one],
    }[axis]
    return torch.stack(rows, dim=-1).reshape(*cos.shape, 3, 3)


class TorchKinematics:
    """Batched forward kinematics of a tree of revolute joints about a coordinate axis (x, y or
    z of the joint frame), in torch (differentiable).

    T_j = T_parent(j) * placement_j * R_axis(q_j), from Pinocchio's joint placements (checked:
    every joint is JointModelRX, RY or RZ).
    """

    def __init__(self, robot: RobotModel, dtype: torch.dtype = torch.float32) -> None:
        model = robot.model
        self.axes = []
        for j in range(1, model.njoints):
            kind = model.joints[j].shortname()
            if kind not in _AXIS_OF_JOINT:
                raise ValueError(
                    f"joint {model.names[j]} is {kind}, expected a revolute joint about x, y or z"
                    " (JointModelRX, RY, RZ)"
                )
            self.axes.append(_AXIS_OF_JOINT[kind])
        self.parents = [int(model.parents[j]) for j in range(model.njoints)]
        self.q_index = [int(model.joints[j].idx_q) for j in range(model.njoints)]
        rot = np.stack([model.jointPlacements[j].rotation for j in range(model.njoints)])
        trans = np.stack([model.jointPlacements[j].translation for j in range(model.njoints)])
        self.dtype = dtype
        self.placement_rot = torch.tensor(rot, dtype=dtype)
        self.placement_trans = torch.tensor(trans, dtype=dtype)

    def joint_transforms(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World rotations (B, J, 3, 3) and positions (B, J, 3) of every joint (0 = world)."""
        batch = q.shape[0]
        cos, sin = torch.cos(q), torch.sin(q)
        # R_axis(q) for every joint at once, per axis in use: (B, nq, 3, 3)
        turns = {a: _axis_rotations(cos, sin, a) for a in sorted(set(self.axes))}
        rots = [torch.eye(3, dtype=q.dtype).expand(batch, 3, 3)]
        poss = [torch.zeros(batch, 3, dtype=q.dtype)]
        for j in range(1, len(self.parents)):
            p = self.parents[j]
            r_parent, t_parent = rots[p], poss[p]
            poss.append(t_parent + r_parent @ self.placement_trans[j])
            turn = turns[self.axes[j - 1]][:, self.q_index[j]]
            rots.append(r_parent @ self.placement_rot[j] @ turn)
        return torch.stack(rots, dim=1), torch.stack(poss, dim=1)


class SphereEnvelope:
    """The robot's sphere envelope, with centres from Pinocchio or batched torch.

    Args:
        robot: the robot model.
        spacing_m: largest gap between sphere centres along a capsule axis.
    """

    def __init__(self, robot: RobotModel, spacing_m: float = 0.05) -> None:
        self.robot = robot
        self.spheres = build_sphere_set(robot, spacing_m)
        self._kin: dict[torch.dtype, TorchKinematics] = {}
        self._joint_ids_t = torch.as_tensor(self.spheres.joint_ids, dtype=torch.long)
        self._joints = [int(j) for j in np.unique(self.spheres.joint_ids)]
        self._order = np.concatenate(
            [np.flatnonzero(self.spheres.joint_ids == j) for j in self._joints]
        )
        self._local_by_joint = [
            self.spheres.local_m[self.spheres.joint_ids == j] for j in self._joints
        ]

    @property
    def radii_m(self) -> np.ndarray:
        """Sphere radii, shape (S,)."""
        return self.spheres.radii_m

    def kinematics(self, dtype: torch.dtype = torch.float32) -> TorchKinematics:
        """The batched torch kinematics for ``dtype`` (built once)."""
        if dtype not in self._kin:
            self._kin[dtype] = TorchKinematics(self.robot, dtype)
        return self._kin[dtype]

    def centres(self, q: np.ndarray) -> np.ndarray:
        """Sphere centres at q by Pinocchio, shape (S, 3), metres."""
        model, data = self.robot.model, self.robot.data
        pin.forwardKinematics(model, data, q)
        parts = []
        for j, local in zip(self._joints, self._local_by_joint):
            m = data.oMi[j]
            parts.append(local @ m.rotation.T + m.translation)
        out = np.empty((len(self.spheres), 3))
        out[self._order] = np.concatenate(parts)
        return out

    def centres_torch(self, q: torch.Tensor) -> torch.Tensor:
        """Sphere centres for a batch, (B, nq) -> (B, S, 3), differentiable w.r.t. q."""
        rot, pos = self.kinematics(q.dtype).joint_transforms(q)
        local = torch.as_tensor(self.spheres.local_m, dtype=q.dtype)
        r = rot[:, self._joint_ids_t]  # (B, S, 3, 3)
        return (r @ local[..., None]).squeeze(-1) + pos[:, self._joint_ids_t]

    def frame_transform_torch(
        self, q: torch.Tensor, frame: str
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """World rotation (B, 3, 3) and position (B, 3) of a robot frame, batched."""
        model = self.robot.model
        f = model.frames[model.getFrameId(frame)]
        rot, pos = self.kinematics(q.dtype).joint_transforms(q)
        fr = torch.as_tensor(f.placement.rotation, dtype=q.dtype)
        ft = torch.as_tensor(f.placement.translation, dtype=q.dtype)
        r_j, p_j = rot[:, f.parentJoint], pos[:, f.parentJoint]
        return r_j @ fr, p_j + (r_j @ ft[:, None]).squeeze(-1)


class EnvelopeClearance:
    """One scenario's envelope spheres under one condition, placed by Pinocchio: joints, local
    centres, radii (the distance label's spheres; ``Scenario.envelope_torch`` places the same
    ones in torch for batches).

    Args:
        scenario: the robot, its sphere envelope and held object.
        condition: c, shape (l,) (empty for the single arm).
    """

    def __init__(self, scenario: Scenario, condition: np.ndarray) -> None:
        self.model = scenario.robot.model
        self.data = self.model.createData()  # its own: the planner's checks use the robot's
        spheres = scenario.envelope.spheres
        frame, held_local, held_radii = scenario.attached_spheres(
            np.asarray(condition, dtype=float).reshape(1, -1)
        )
        f = self.model.frames[self.model.getFrameId(frame)]
        held_in_joint = held_local[0] @ f.placement.rotation.T + f.placement.translation
        self.joint_ids = np.concatenate(
            [spheres.joint_ids, np.full(len(held_radii[0]), int(f.parentJoint))]
        )
        self.local_m = np.concatenate([spheres.local_m, held_in_joint])
        """Sphere centres in their joint's frame, (S + K, 3), metres."""
        self.radii_m = np.concatenate([spheres.radii_m, held_radii[0]])

    def centres(self, q: np.ndarray) -> np.ndarray:
        """Sphere centres at q (nq,), radians, in the world frame, (S + K, 3), metres."""
        pin.forwardKinematics(self.model, self.data, q)
        return self._centres()

    def _centres(self) -> np.ndarray:
        oMi = self.data.oMi
        rot = np.array([oMi[j].rotation for j in range(self.model.njoints)])
        pos = np.array([oMi[j].translation for j in range(self.model.njoints)])
        return np.einsum("sij,sj->si", rot[self.joint_ids], self.local_m) + pos[self.joint_ids]
