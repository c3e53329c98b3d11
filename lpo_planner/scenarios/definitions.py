"""A planning scenario built from its file (``config/scenarios/<name>.yaml``, ``spec``).

The shipped scenarios are the paper's three (section V-A, Fig. 4) and a UR5 of our own:

================================  ====  ===========  ======  =================================
name                              DoF   constraint   latent  condition c
================================  ====  ===========  ======  =================================
``panda_orientation``             7     2 rows       5       none (the held cup stays upright)
``panda_dual``                    14    6 rows       8       (d1 [m], d2 [m], th [rad])
``panda_dual_orientation``        14    8 rows       6       same as ``panda_dual``
``ur5_orientation``               6     2 rows       4       none (the held cup stays upright)
================================  ====  ===========  ======  =================================

A scenario bundles the robot, its constraint, the object it holds (a cylinder, or the closed
chain's tray, which depends on c), the fixed scene objects (fixtures), the 32^3 voxel grid the
networks see, and the sphere envelope (robot + held object) behind the distance labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import torch

from lpo_planner.kinematics.constraints import (
    ClosedChainConstraint,
    ClosedChainLevelConstraint,
    Constraint,
    OrientationConstraint,
    StackedConstraint,
    tray_placement,
    tray_size_m,
)
from lpo_planner.kinematics.robot import RobotModel, load_robot
from lpo_planner.scenarios import SCENARIO_NAMES
from lpo_planner.scenarios.catalog import scenario_spec
from lpo_planner.scenarios.spec import ScenarioSpec
from lpo_planner.world.collision import (
    AttachedObject,
    CollisionChecker,
    MapGeometry,
    held_cylinder,
    tray,
)
from lpo_planner.world.envelope import SphereEnvelope, box_sphere_grid, cylinder_spheres
from lpo_planner.world.geometry import Box, GridSpec


@dataclass
class Scenario:
    """One planning scenario.

    Attributes:
        name: the scenario file's stem (one of ``SCENARIO_NAMES``).
        spec: the scenario file, read (its scenes, tiers and held object).
        robot: the kinematic model.
        constraint: h(q, c) with its condition bounds and default.
        latent_dim: n - l, the paper's CVAE latent size (section III-B); the default of
            a model, which may set its own (``CVAEConfig.latent_dim``).
        grid: the voxel grid of the networks (32^3).
        fixed_boxes: obstacles present in every scene (shelf or tables).
        envelope: the robot's sphere envelope.
        fallback_replans: LCBiRRT's default ``fallback_replans`` (``LCBiRRTOptions``): after
            this many rejected candidate paths the latent trees give way to CBiRRT2; 0 is off.
            Off on the single arm, where CBiRRT2 is no help where the latent search struggles
            (a start boxed in under the shelf).
        label_max_iterations: Newton steps per projection in data generation (500 in the paper's
            reference code).
    """

    name: str
    spec: ScenarioSpec
    robot: RobotModel
    constraint: Constraint
    latent_dim: int
    grid: GridSpec
    fixed_boxes: tuple[Box, ...]
    envelope: SphereEnvelope
    fallback_replans: int = 0
    label_max_iterations: int = 500

    @property
    def condition_dim(self) -> int:
        """Size of c (0 without a closed chain)."""
        return self.constraint.condition_dim

    @property
    def holds_tray(self) -> bool:
        """Whether the held object is the closed chain's tray (else a cylinder)."""
        return self.spec.held_object.type == "tray"

    def held_object(self, c) -> AttachedObject:
        """The held object for a validated condition c."""
        held = self.spec.held_object
        if held.type == "tray":
            return tray(self.robot, c, held.frame)
        return held_cylinder(
            self.robot, held.radius_m, held.length_m, held.offset_m, held.frame, held.axis
        )

    def held_offset(self, c) -> pin.SE3:
        """Pose of the held point (tray centre, or the cylinder's frame origin) in the held
        object's frame; the scenes place start and goal by this point."""
        return tray_placement(c) if self.holds_tray else pin.SE3.Identity()

    def attached_objects(self, c) -> list[AttachedObject]:
        """What the robot holds for condition c."""
        return [self.held_object(self.constraint.check_condition(c))]

    def collision_checker(
        self,
        c,
        boxes=(),
        occupancy: np.ndarray | None = None,
        grid: GridSpec | None = None,
        include_fixed: bool = True,
        map_geometry: MapGeometry | None = None,
    ) -> CollisionChecker:
        """A Coal checker for condition c with the fixed objects (unless ``include_fixed`` is
        False) plus ``boxes``, and optionally an occupancy grid laid out by ``grid`` (default:
        ``self.grid``; any grid works for exact checks, e.g. a finer sensor map) or a map already
        built into obstacles (``map_geometry``)."""
        grid = (grid or self.grid) if occupancy is not None else None
        fixed = tuple(self.fixed_boxes) if include_fixed else ()
        return CollisionChecker(
            self.robot,
            self.attached_objects(c),
            tuple(boxes),
            occupancy,
            grid,
            fixtures=fixed,
            map_geometry=map_geometry,
        )

    def attached_spheres(self, conditions: np.ndarray) -> tuple[str, np.ndarray, np.ndarray]:
        """Spheres covering the held object, in the frame it is attached to.

        Args:
            conditions: shape (B, l).

        Returns:
            the frame name, centres (B, K, 3) in that frame, radii (B, K), metres.
        """
        conditions = np.atleast_2d(np.asarray(conditions, dtype=float))
        batch = conditions.shape[0]
        if self.holds_tray:
            sizes = np.stack([tray_size_m(c) for c in conditions])
            local, radii = box_sphere_grid(sizes)
            out = np.empty_like(local)
            for b, c in enumerate(conditions):
                p = tray_placement(c)
                out[b] = local[b] @ p.rotation.T + p.translation
            return self.spec.held_object.frame, out, radii
        obj = self.held_object(self.constraint.default_condition)
        local, radii = cylinder_spheres(obj.shape.radius_m, obj.shape.length_m)
        local = local @ obj.placement.rotation.T + obj.placement.translation
        return obj.frame, np.repeat(local[None], batch, 0), np.repeat(radii[None], batch, 0)

    def envelope_torch(
        self, q: torch.Tensor, conditions: np.ndarray
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """All envelope spheres (robot + held object) for a batch.

        Args:
            q: configurations, (B, nq).
            conditions: (B, l) (l may be 0).

        Returns:
            centres (B, S + K, 3), differentiable w.r.t. q, and radii (B, S + K), metres.
        """
        batch = q.shape[0]
        robot_c = self.envelope.centres_torch(q)
        frame, local, radii = self.attached_spheres(np.asarray(conditions).reshape(batch, -1))
        rot, pos = self.envelope.frame_transform_torch(q, frame)
        local_t = torch.as_tensor(local, dtype=q.dtype)
        held = local_t @ rot.transpose(1, 2) + pos[:, None, :]
        robot_r = torch.as_tensor(self.envelope.radii_m, dtype=q.dtype).expand(batch, -1)
        return torch.cat([robot_c, held], dim=1), torch.cat(
            [robot_r, torch.as_tensor(radii, dtype=q.dtype)], dim=1
        )


def build_constraint(spec: ScenarioSpec, robot: RobotModel) -> Constraint:
    """The constraint of a scenario file: its rows in file order, a closed chain with ``level``
    as one 8-row ``ClosedChainLevelConstraint``, several entries stacked.

    Raises:
        ScenarioFileError: a frame the robot does not have.
    """
    parts: list[Constraint] = []
    level = any(c.type == "level" for c in spec.constraints)
    for i, c in enumerate(spec.constraints):
        frames = (c.frame,) if c.type == "axis_fixed" else c.frames
        for frame in frames:
            if not robot.model.existFrame(frame):
                raise spec.error(f"constraint[{i}]", f"no frame {frame!r} in the robot")
        if c.type == "axis_fixed":
            parts.append(OrientationConstraint(robot, c.frame, c.local_axis, c.world_axis))
        elif c.type == "closed_chain":
            kind = ClosedChainLevelConstraint if level else ClosedChainConstraint
            parts.append(
                kind(robot, c.frames, c.condition_lower, c.condition_upper, c.condition_default)
            )
    return parts[0] if len(parts) == 1 else StackedConstraint(parts)


def scenario_from_spec(spec: ScenarioSpec) -> Scenario:
    """Build the scenario of a read file.

    Raises:
        ScenarioFileError: the robot does not load, or a frame or link the file names is absent.
    """
    robot = load_robot(spec.robot, spec.path)
    if not robot.model.existFrame(spec.held_object.frame):
        raise spec.error("held_object.frame", f"no frame {spec.held_object.frame!r} in the robot")
    try:
        grid = GridSpec.from_extents(spec.grid_lower_m, spec.grid_upper_m)
    except ValueError as exc:
        raise spec.error("grid", str(exc)) from None
    return Scenario(
        spec.name,
        spec,
        robot,
        build_constraint(spec, robot),
        latent_dim=spec.latent_dim,
        grid=grid,
        fixed_boxes=tuple(Box(center_m=b.center_m, size_m=b.size_m) for b in spec.fixtures),
        envelope=SphereEnvelope(robot),
        fallback_replans=spec.fallback_replans,
        label_max_iterations=spec.label_max_iterations,
    )


def load_scenario(name: str) -> Scenario:
    """Build a scenario by name from its file.

    Raises:
        ValueError: an unknown name (``ScenarioFileError``, a ValueError, for a broken file).
    """
    return scenario_from_spec(scenario_spec(name))


__all__ = ["SCENARIO_NAMES", "Scenario", "build_constraint", "load_scenario", "scenario_from_spec"]
