"""Scenes (obstacles, occupancy grid, SDF) and planning problems, each from one integer seed.

Obstacle randomisation (ours; the reference never published its own), set by the scenario
file's ``scenes`` section, designed so that the direct path between start and goal collides
while detours exist. The held point (the hand TCP holding a cup, or the tray centre) starts in
``start_region_m`` and ends in ``goal_region_m``; ``boxes`` random boxes (edges in
``box_edge_m``) clutter ``clutter_region_m``, the first centred on the held point halfway along
the obstacle-free direct geodesic where ``first_box_on_direct_path``. The shipped scenarios:

* ``panda_orientation``: the start puts the hand under the shelf board, the goal above it, so
  the board lies between them; three boxes (5-20 cm) in front of the robot.
* ``panda_dual`` / ``panda_dual_orientation``: the level tray starts above one table and ends
  above the other; one box on the direct path, two more between the tables (5-20 cm).

Boxes that would touch the start or goal configuration are redrawn. The same seed gives the
same scene and problem on one machine (numpy Generator seeded with (the file's
``seed_stream``, seed)). On another CPU the floating-point results differ in the last bits, and
an endpoint sampler walking the goal from the start (``goal_from_start``: Newton projections of
random 14-joint configurations, then a continuation walk) amplifies such differences: a 1e-15 rad
change in one projection's start can move the goal by radians, so another CPU may draw other
endpoints from the same seed. A committed problem is therefore its stored arrays
(``problems.ProblemSet``), not its regeneration.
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
from lpo_planner.scenarios.catalog import scenario_spec
from lpo_planner.scenarios.definitions import Scenario
from lpo_planner.world.collision import CollisionChecker
from lpo_planner.world.geometry import Box
from lpo_planner.world.sdf import SignedDistanceField
from lpo_planner.world.voxelize import voxelize_boxes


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
    """The random generator of one seed of one scenario (its file's ``seed_stream``)."""
    return np.random.default_rng([scenario_spec(scenario).seed_stream, int(seed)])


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


def _random_box(rng: np.random.Generator, lo, hi, edge_m) -> Box:
    return Box(center_m=rng.uniform(lo, hi), size_m=rng.uniform(*edge_m, 3))


def region(corners) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) arrays of a scenario file's region, metres."""
    return np.array(corners[0], dtype=float), np.array(corners[1], dtype=float)


_LEVEL_CHAINS: dict[int, tuple[RobotModel, ClosedChainLevelConstraint]] = {}
"""One level closed chain per robot (keyed by id, the robot kept alive beside it): building one
per endpoint attempt was an eighth of ``make_problem``'s time."""


def _level_chain(scenario: Scenario) -> ClosedChainLevelConstraint:
    """The scenario's closed chain with the tray level (``level_endpoints``)."""
    robot = scenario.robot
    if id(robot) not in _LEVEL_CHAINS:
        (chain,) = (c for c in scenario.spec.constraints if c.type == "closed_chain")
        level = ClosedChainLevelConstraint(
            robot,
            chain.frames,
            chain.condition_lower,
            chain.condition_upper,
            chain.condition_default,
        )
        _LEVEL_CHAINS[id(robot)] = (robot, level)
    return _LEVEL_CHAINS[id(robot)][1]


def _held_point_constraint(
    scenario: Scenario, c: np.ndarray, target: np.ndarray
) -> StackedConstraint:
    """The scenario's constraint (the level chain with ``level_endpoints``) plus the held point
    (``Scenario.held_offset``) at ``target``."""
    robot, frame = scenario.robot, scenario.spec.held_object.frame
    base = _level_chain(scenario) if scenario.spec.scenes.level_endpoints else scenario.constraint
    if scenario.holds_tray:
        point = PointPositionConstraint(robot, frame, target, tray_placement(c).translation)
    else:
        point = PointPositionConstraint(robot, frame, target)
    return StackedConstraint([base, point])


def held_point(scenario: Scenario, q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """World position of the held point (the cylinder's frame origin, or the tray centre) at q,
    metres."""
    pose = scenario.robot.frame_pose(q, scenario.spec.held_object.frame)
    return pose * tray_placement(c).translation if scenario.holds_tray else pose.translation


def held_point_of_pose(scenario: Scenario, q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The held point at q as the translation of the held point's pose (the same point as
    ``held_point``, by the other product; the box placement of the scenes and tiers)."""
    pose = scenario.robot.frame_pose(q, scenario.spec.held_object.frame)
    return (pose * scenario.held_offset(c)).translation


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

    The held point is the cylinder's frame origin or the tray centre (``held_point``).
    Projections start from uniform random configurations; with ``near``, the held point is
    instead walked from its position at ``near`` to the target in ``continuation_steps``
    projections, each from the last (numerical continuation), which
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
    With ``goal_from_start`` the goal is walked from the start, so both lie in one
    inverse-kinematics branch (on the dual Panda, from independent random starts about half the
    pairs were disconnected)."""
    start = sample_endpoint(scenario, c, *start_region, free, rng)
    if start is None:
        return None
    near = start if scenario.spec.scenes.goal_from_start else None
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
    spec = scenario.spec.scenes
    start_region, goal_region = region(spec.start_region_m), region(spec.goal_region_m)
    c_lo, c_hi = region(spec.clutter_region_m)
    for _ in range(max_attempts):
        c = random_condition(scenario, rng)
        free = scenario.collision_checker(c)
        ends = sample_endpoints(scenario, c, start_region, goal_region, free, rng)
        if ends is None:
            continue
        start, goal = ends
        boxes: list[Box] = []
        if spec.first_box_on_direct_path:
            # one box where the held point is halfway along the obstacle-free direct geodesic
            walk = direct_geodesic(scenario, free, c, start, goal)
            mid = held_point_of_pose(scenario, walk.waypoints[len(walk.waypoints) // 2], c)
            centre_lo, centre_hi = mid - 0.05, mid + 0.05
        for i in range(spec.boxes):
            for _ in range(50):
                if spec.first_box_on_direct_path and i == 0:
                    box = _random_box(rng, centre_lo, centre_hi, spec.box_edge_m)
                else:
                    box = _random_box(rng, c_lo, c_hi, spec.box_edge_m)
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
