"""Scenes (obstacles, occupancy grid, SDF) and planning problems, each from one integer seed.

Obstacle randomisation (ours; the reference never published its own), designed so that the
direct path between start and goal collides while detours exist:

* ``panda_orientation``: the hand holds an upright cup (held cylinder). The start puts the hand
  under the shelf board, the goal above it, so the board lies between them; three random boxes
  (edges 5-20 cm) clutter the space in front of the robot.
* ``panda_dual`` / ``panda_dual_orientation``: the level tray starts above one table (centre in
  [0.4, 0.6] x [0.45, 0.65] x [0.65, 0.75] m) and ends above the other (y mirrored). One box is
  centred on the tray's position halfway along the obstacle-free direct geodesic, two more lie
  at random between the tables (edges 5-20 cm).

Boxes that would touch the start or goal configuration are redrawn. The same seed gives the
same scene and problem on one machine (numpy Generator seeded with (scenario index, seed)). On
another CPU the floating-point results differ in the last bits, and the dual-arm endpoint
sampler (Newton projections of random 14-joint configurations, then a continuation walk)
amplifies such differences: a 1e-15 rad change in one projection's start can move the goal by
radians, so another CPU may draw other endpoints from the same seed. A committed problem is
therefore its stored arrays (``problems.ProblemSet``), not its regeneration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lpo_planner.kinematics.constraints import (
    ClosedChainLevelConstraint,
    PointPositionConstraint,
    StackedConstraint,
    project,
    tray_placement,
)
from lpo_planner.kinematics.robot import RobotModel
from lpo_planner.planning.geodesic import motion_valid
from lpo_planner.scenarios.definitions import SCENARIO_NAMES, Scenario
from lpo_planner.world.collision import CollisionChecker
from lpo_planner.world.geometry import Box
from lpo_planner.world.sdf import SignedDistanceField
from lpo_planner.world.voxelize import voxelize_boxes

BOX_EDGE_RANGE_M = (0.05, 0.2)
"""Edge lengths of random boxes, metres."""
N_RANDOM_BOXES = 3


@dataclass(frozen=True, eq=False)
class Scene:
    """Random obstacles plus the scenario's fixed objects, voxelised, with the SDF.

    Attributes:
        scenario: scenario name.
        seed: the seed it was drawn from.
        boxes: the random obstacles (the fixed ones are ``Scenario.fixed_boxes``).
        occupancy: bool (32, 32, 32) over the scenario grid; fixed + random boxes.
        sdf: signed distance field of ``occupancy``, metres.
    """

    scenario: str
    seed: int
    boxes: tuple[Box, ...]
    occupancy: np.ndarray
    sdf: SignedDistanceField


@dataclass(frozen=True, eq=False)
class Problem:
    """A planning problem: scene, condition, start and goal on the manifold, collision-free.

    Attributes:
        scene: the scene.
        condition: c, shape (l,).
        start, goal: configurations, shape (nq,), radians.
        direct_path_collides: the direct discrete geodesic from start to goal is invalid.
        direct_path_reason: why (or "valid").
    """

    scene: Scene
    condition: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    direct_path_collides: bool
    direct_path_reason: str


def scene_rng(scenario: str, seed: int) -> np.random.Generator:
    """The random generator of one seed of one scenario."""
    return np.random.default_rng([SCENARIO_NAMES.index(scenario), int(seed)])


def build_scene(scenario: Scenario, seed: int, boxes) -> Scene:
    """Voxelise fixed + random boxes over the scenario grid and compute the SDF."""
    boxes = tuple(boxes)
    occupancy = voxelize_boxes(list(scenario.fixed_boxes) + list(boxes), scenario.grid)
    return Scene(
        scenario.name,
        int(seed),
        boxes,
        occupancy,
        SignedDistanceField.from_occupancy(occupancy, scenario.grid),
    )


def _random_box(rng: np.random.Generator, lo, hi) -> Box:
    return Box(center_m=rng.uniform(lo, hi), size_m=rng.uniform(*BOX_EDGE_RANGE_M, 3))


def _endpoint_regions(
    scenario: Scenario,
) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """(lo, hi) of the start and goal regions of the held point (hand TCP or tray centre)."""
    if scenario.dual_arm:
        start = (np.array([0.4, 0.45, 0.65]), np.array([0.6, 0.65, 0.75]))
        goal = (start[0] * [1, -1, 1], start[1] * [1, -1, 1])
        return start, (np.minimum(*goal), np.maximum(*goal))
    return (np.array([0.5, -0.2, 0.2]), np.array([0.62, 0.2, 0.3])), (
        np.array([0.45, -0.2, 0.6]),
        np.array([0.6, 0.2, 0.8]),
    )


def _clutter_region(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    if scenario.dual_arm:
        return np.array([0.3, -0.25, 0.65]), np.array([0.8, 0.25, 1.1])
    return np.array([0.2, -0.6, 0.1]), np.array([0.8, 0.6, 1.0])


_LEVEL_CHAINS: dict[int, tuple[RobotModel, ClosedChainLevelConstraint]] = {}
"""One level closed chain per dual-arm robot (keyed by id, the robot kept alive beside it):
building one per endpoint attempt was an eighth of ``make_problem``'s time."""


def _level_chain(robot: RobotModel) -> ClosedChainLevelConstraint:
    if id(robot) not in _LEVEL_CHAINS:
        _LEVEL_CHAINS[id(robot)] = (robot, ClosedChainLevelConstraint(robot))
    return _LEVEL_CHAINS[id(robot)][1]


def _held_point_constraint(
    scenario: Scenario, c: np.ndarray, target: np.ndarray
) -> StackedConstraint:
    """The scenario's constraint (level tray for both dual-arm scenarios) plus the held point
    (hand TCP, or tray centre) at ``target``."""
    robot = scenario.robot
    if scenario.dual_arm:
        point = PointPositionConstraint(
            robot, robot.ee_frames[0], target, tray_placement(c).translation
        )
        return StackedConstraint([_level_chain(robot), point])
    return StackedConstraint(
        [scenario.constraint, PointPositionConstraint(robot, robot.ee_frames[0], target)]
    )


def held_point(scenario: Scenario, q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """World position of the held point (hand TCP, or tray centre) at q, metres."""
    pose = scenario.robot.frame_pose(q, scenario.robot.ee_frames[0])
    return pose * tray_placement(c).translation if scenario.dual_arm else pose.translation


def sample_endpoint(
    scenario: Scenario,
    c: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    checker: CollisionChecker,
    rng: np.random.Generator,
    tries: int = 200,
    near: np.ndarray | None = None,
    continuation_steps: int = 10,
) -> np.ndarray | None:
    """A collision-free configuration on the manifold whose held point lies in [lo, hi].

    The held point is the hand TCP (single arm) or the tray centre (dual arm, with the tray
    level in both dual-arm scenarios). Projections start from uniform random configurations;
    with ``near``, the held point is instead walked from its position at ``near`` to the target
    in ``continuation_steps`` projections, each from the last (numerical continuation), which
    keeps the arms in the inverse-kinematics branch of ``near``. Returns None when ``tries``
    attempts all fail.
    """
    robot = scenario.robot
    for _ in range(tries):
        target = rng.uniform(lo, hi)
        if near is None:
            res = project(
                _held_point_constraint(scenario, c, target),
                robot.random_configurations(rng, 1)[0],
                c,
                validate=False,
            )
        else:
            origin, q = held_point(scenario, near, c), near
            for t in np.arange(1, continuation_steps + 1) / continuation_steps:
                res = project(
                    _held_point_constraint(scenario, c, origin + t * (target - origin)),
                    q,
                    c,
                    validate=False,
                )
                if not res.converged:
                    break
                q = res.q
        if res.converged and checker.is_valid(res.q):
            return res.q
    return None


def random_condition(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """A condition drawn uniformly within the scenario's bounds (its default without one)."""
    if scenario.condition_dim:
        return rng.uniform(
            scenario.constraint.condition_lower, scenario.constraint.condition_upper
        )
    return scenario.constraint.default_condition.copy()


def sample_endpoints(
    scenario: Scenario, c, start_region, goal_region, free: CollisionChecker, rng
) -> tuple[np.ndarray, np.ndarray] | None:
    """A start in ``start_region`` and a goal in ``goal_region`` ((lo, hi) of the held point,
    metres), both valid under ``free`` (``sample_endpoint``); None when either cannot be drawn.
    On the dual arm the goal is projected from the start, so both lie in one inverse-kinematics
    branch (from independent random starts about half the pairs were disconnected)."""
    start = sample_endpoint(scenario, c, *start_region, free, rng)
    if start is None:
        return None
    near = start if scenario.dual_arm else None
    goal = sample_endpoint(scenario, c, *goal_region, free, rng, near=near)
    return None if goal is None else (start, goal)


def direct_geodesic(scenario: Scenario, checker: CollisionChecker, c, a, b):
    """The discrete geodesic from a to b on the scenario's manifold under ``checker``
    (``geodesic.motion_valid``); ``Problem.direct_path_collides`` is ``not .valid``."""

    def proj(q):
        r = project(scenario.constraint, q, c, validate=False)
        return r.q, r.converged

    return motion_valid(checker, proj, a, b)


def make_problem(scenario: Scenario, seed: int, max_attempts: int = 20) -> Problem:
    """Draw one problem (and its scene) from ``seed``; deterministic.

    Raises:
        RuntimeError: if no valid start/goal pair is found in ``max_attempts`` attempts.
    """
    rng = scene_rng(scenario.name, seed)
    (s_lo, s_hi), (g_lo, g_hi) = _endpoint_regions(scenario)
    for _ in range(max_attempts):
        c = random_condition(scenario, rng)
        free = scenario.collision_checker(c)
        ends = sample_endpoints(scenario, c, (s_lo, s_hi), (g_lo, g_hi), free, rng)
        if ends is None:
            continue
        start, goal = ends
        boxes: list[Box] = []
        c_lo, c_hi = _clutter_region(scenario)
        if scenario.dual_arm:
            # one box where the tray is halfway along the obstacle-free direct geodesic
            walk = direct_geodesic(scenario, free, c, start, goal)
            mid = walk.waypoints[len(walk.waypoints) // 2]
            pose = scenario.robot.frame_pose(mid, scenario.robot.ee_frames[0]) * tray_placement(c)
            centre_lo = pose.translation - 0.05
            centre_hi = pose.translation + 0.05
        for i in range(N_RANDOM_BOXES):
            for _ in range(50):
                if scenario.dual_arm and i == 0:
                    box = _random_box(rng, centre_lo, centre_hi)
                else:
                    box = _random_box(rng, c_lo, c_hi)
                probe = scenario.collision_checker(c, [box])
                if probe.is_valid(start) and probe.is_valid(goal):
                    boxes.append(box)
                    break
        scene = build_scene(scenario, seed, boxes)
        checker = scenario.collision_checker(c, boxes)
        direct = direct_geodesic(scenario, checker, c, start, goal)
        return Problem(scene, c, start, goal, not direct.valid, direct.reason)
    raise RuntimeError(
        f"{scenario.name} seed {seed}: no valid start/goal pair in {max_attempts} attempts"
    )
