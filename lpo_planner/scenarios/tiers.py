"""Benchmark tiers: the standard problems, a hard tier and a foreign tier per scenario.

* ``standard``: ``scenes.make_problem`` (the generator the training scenes come from), seeds
  ``BENCHMARK_SEED_BASE + k``.
* ``hard``: narrow passages on held-out seeds (``TIER_SEED_BASE["hard"] + k``), with the
  scenario's fixtures. Single arm: a second board 40 cm above the shelf's, and a front panel on
  each of the two compartments with one window (``SHELF_WINDOW_M``); the cup goes from deep under
  the lower board (hand TCP in [0.6, 0.7] x [-0.25, 0.25] x [0.12, 0.25] m) into the upper
  compartment ([0.58, 0.68] x [-0.25, 0.25] x [0.55, 0.68] m), both drawn with the panels in
  place. Dual arm: a board over each table (``TABLE_SHELF_Z_M``), the tray starting under one
  and ending under the other. Then boxes of 8-25 cm (``HARD_BOXES`` single arm,
  ``HARD_BOXES_DUAL`` dual arm) centred within 8 cm of the held point's positions along the
  direct geodesic (fractions 0.15-0.85), walling off the direct motion with gaps between them.
  A problem is kept only when screening runs show it hard and solvable
  (``bench.tier_generation``).
* ``foreign``: a generator the networks never saw in training: no fixtures (the shelf or the
  tables are absent, also from the occupancy grid), 0-6 boxes of 3-30 cm anywhere in reach,
  and 20-60 (``CLUTTER_CELLS``) cubes of one grid cell (sensor-like speckle), with other
  endpoint regions (single arm: hand TCP from [0.3, 0.7] x [-0.5, 0.5] x [0.1, 0.5] m to the
  same box 0.4 m higher; dual arm: tray centre from y in [0.2, 0.6] m to y in [-0.6, -0.2] m,
  x in [0.35, 0.65] m, z in [0.6, 1.0] m).

Every tier's problem is a ``scenes.Problem`` and its set is stored like the standard one
(``problems.save_problem_set``, ``problem_set_path(scenario, tier)``); planners and scenes of a
tier use ``tier_scenario(scenario, tier)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lpo_planner.kinematics.constraints import tray_placement
from lpo_planner.scenarios.definitions import Scenario
from lpo_planner.scenarios.scenes import (
    Problem,
    build_scene,
    direct_geodesic,
    held_point,
    random_condition,
    sample_endpoints,
    scene_rng,
)
from lpo_planner.world.geometry import Box

TIERS = ("standard", "hard", "foreign")
"""The benchmark tiers, in table order."""
TIER_SEED_BASE = {"standard": 500_000, "hard": 700_000, "foreign": 800_000}
"""Seed of problem 0 of each tier; training scenes use seeds below 500,000."""
HARD_BOXES = 6
HARD_BOX_EDGE_M = (0.08, 0.25)
HARD_BOXES_DUAL = 4
UPPER_SHELF = (
    # A second board 40 cm above the fixture's, with its side walls raised to meet it.
    Box(center_m=(0.6, 0.0, 0.85), size_m=(0.3, 0.8, 0.04)),
    Box(center_m=(0.6, 0.42, 0.79), size_m=(0.3, 0.04, 0.18)),
    Box(center_m=(0.6, -0.42, 0.79), size_m=(0.3, 0.04, 0.18)),
)
"""The single arm's hard scenes: the cup goes from deep under the fixture's board into the
compartment between it and this upper board, each compartment closed in front by a panel with
one window (``_window_panel``)."""
SHELF_WINDOW_M = ((0.26, 0.34), (0.22, 0.30))
"""Width (y) and height (z) ranges of the windows in the shelf's front panels, metres."""
TABLE_SHELF_Z_M = (0.95, 1.05)
"""Height range of the board over each table in the dual-arm hard scenes (x 0.41-0.75 m, the
table's width), metres: the tray starts and ends under one."""
FOREIGN_BOXES = (0, 6)
FOREIGN_BOX_EDGE_M = (0.03, 0.30)
CLUTTER_CELLS = (20, 60)
"""Number of one-cell cubes of sensor-like clutter in a foreign scene (inclusive range)."""


def check_tier(tier: str) -> str:
    """``tier`` if known; raises ValueError naming the known tiers."""
    if tier not in TIERS:
        raise ValueError(f"unknown tier {tier!r}; known: {', '.join(TIERS)}")
    return tier


def tier_scenario(scenario: Scenario, tier: str) -> Scenario:
    """The scenario as a tier's problems use it: without its fixtures on the foreign tier."""
    check_tier(tier)
    if tier == "foreign" and scenario.fixed_boxes:
        return dataclasses.replace(scenario, fixed_boxes=())
    return scenario


def _reach(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the box centres of the foreign tier: the space the arms reach, metres."""
    if scenario.dual_arm:
        return np.array([0.2, -0.6, 0.5]), np.array([0.9, 0.6, 1.3])
    return np.array([-0.3, -0.8, 0.0]), np.array([0.8, 0.8, 1.2])


def _regions(scenario: Scenario, tier: str):
    """(start lo, hi), (goal lo, hi) of the held point on a tier, metres."""
    if tier == "hard" and not scenario.dual_arm:
        return (np.array([0.6, -0.25, 0.12]), np.array([0.7, 0.25, 0.25])), (
            np.array([0.58, -0.25, 0.55]),
            np.array([0.68, 0.25, 0.68]),
        )
    if tier == "foreign":
        if scenario.dual_arm:
            return (np.array([0.35, 0.2, 0.6]), np.array([0.65, 0.6, 1.0])), (
                np.array([0.35, -0.6, 0.6]),
                np.array([0.65, -0.2, 1.0]),
            )
        return (np.array([0.3, -0.5, 0.1]), np.array([0.7, 0.5, 0.5])), (
            np.array([0.3, -0.5, 0.5]),
            np.array([0.7, 0.5, 0.9]),
        )
    from lpo_planner.scenarios.scenes import _endpoint_regions

    return _endpoint_regions(scenario)


def _held_positions(scenario: Scenario, c: np.ndarray, walk: np.ndarray) -> np.ndarray:
    """Held point (hand TCP or tray centre) along a walk of configurations, (k, 3) metres."""
    robot = scenario.robot
    if scenario.dual_arm:
        offset = tray_placement(c)
        return np.array(
            [(robot.frame_pose(q, robot.ee_frames[0]) * offset).translation for q in walk]
        )
    return np.array([held_point(scenario, q, c) for q in walk])


def _keep(scenario: Scenario, c, box: Box, start, goal, free_boxes=()) -> bool:
    probe = scenario.collision_checker(c, [*free_boxes, box])
    return probe.is_valid(start) and probe.is_valid(goal)


def _window_panel(
    axis: int, at_m: float, lo: np.ndarray, hi: np.ndarray, centre, size, thickness_m=0.02
) -> list[Box]:
    """A panel normal to world ``axis`` at ``at_m``, spanning [lo, hi] in the other two axes
    (in increasing axis order), with a window of ``size`` at ``centre`` (clipped to the panel):
    up to four boxes around the window."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    w_lo = np.maximum(np.asarray(centre) - np.asarray(size) / 2, lo)
    w_hi = np.minimum(np.asarray(centre) + np.asarray(size) / 2, hi)
    pieces = [  # (lo, hi) in the panel's two axes: below, above, left, right of the window
        ((lo[0], lo[1]), (hi[0], w_lo[1])),
        ((lo[0], w_hi[1]), (hi[0], hi[1])),
        ((lo[0], w_lo[1]), (w_lo[0], w_hi[1])),
        ((w_hi[0], w_lo[1]), (hi[0], w_hi[1])),
    ]
    others = [a for a in range(3) if a != axis]
    boxes = []
    for (a0, b0), (a1, b1) in pieces:
        if a1 - a0 < 1e-3 or b1 - b0 < 1e-3:
            continue
        centre_m, size_m = np.zeros(3), np.zeros(3)
        centre_m[axis], size_m[axis] = at_m, thickness_m
        centre_m[others] = ((a0 + a1) / 2, (b0 + b1) / 2)
        size_m[others] = (a1 - a0, b1 - b0)
        boxes.append(Box(center_m=centre_m, size_m=size_m))
    return boxes


def _structure(scenario: Scenario, tier: str, rng: np.random.Generator) -> list[Box]:
    """Boxes of a tier present before the endpoints are drawn, on the hard tier: the single
    arm's upper board and a front panel with a window on each compartment; a board over each
    table of the dual arms."""
    if tier != "hard":
        return []
    if scenario.dual_arm:
        return [
            Box(center_m=(0.58, y, rng.uniform(*TABLE_SHELF_Z_M)), size_m=(0.34, 0.9, 0.04))
            for y in (0.6, -0.6)
        ]
    boxes = list(UPPER_SHELF)
    for z_lo, z_hi, z_mid in ((0.0, 0.43, (0.12, 0.28)), (0.47, 0.83, (0.55, 0.72))):
        size = (rng.uniform(*SHELF_WINDOW_M[0]), rng.uniform(*SHELF_WINDOW_M[1]))
        centre = (rng.uniform(-0.15, 0.15), rng.uniform(*z_mid))
        boxes += _window_panel(0, 0.44, (-0.44, z_lo), (0.44, z_hi), centre, size)
    return boxes


def _hard_boxes(scenario, c, start, goal, rng, free) -> list[Box]:
    walk = direct_geodesic(scenario, free, c, start, goal).waypoints
    points = _held_positions(scenario, c, walk)
    boxes: list[Box] = []
    for _ in range(HARD_BOXES_DUAL if scenario.dual_arm else HARD_BOXES):
        for _ in range(50):
            t = rng.uniform(0.15, 0.85)
            centre = points[int(t * (len(points) - 1))] + rng.uniform(-0.08, 0.08, 3)
            box = Box(center_m=centre, size_m=rng.uniform(*HARD_BOX_EDGE_M, 3))
            if _keep(scenario, c, box, start, goal, ()):
                boxes.append(box)
                break
    return boxes


def _foreign_boxes(scenario, c, start, goal, rng, free) -> list[Box]:
    lo, hi = _reach(scenario)
    boxes: list[Box] = []
    for _ in range(int(rng.integers(FOREIGN_BOXES[0], FOREIGN_BOXES[1] + 1))):
        for _ in range(50):
            box = Box(center_m=rng.uniform(lo, hi), size_m=rng.uniform(*FOREIGN_BOX_EDGE_M, 3))
            if _keep(scenario, c, box, start, goal, ()):
                boxes.append(box)
                break
    cell = float(scenario.grid.resolution_m)
    for _ in range(int(rng.integers(CLUTTER_CELLS[0], CLUTTER_CELLS[1] + 1))):
        for _ in range(20):
            box = Box(center_m=rng.uniform(lo, hi), size_m=np.full(3, cell))
            if _keep(scenario, c, box, start, goal, ()):
                boxes.append(box)
                break
    return boxes


def make_tier_problem(scenario: Scenario, tier: str, seed: int, max_attempts: int = 20) -> Problem:
    """Draw one problem of the ``hard`` or ``foreign`` tier from ``seed`` (deterministic on one
    machine). ``scenario`` is the plain scenario; the problem's scene is built for
    ``tier_scenario(scenario, tier)``.

    Raises:
        ValueError: for the standard tier (``scenes.make_problem`` draws those) or an unknown one.
        RuntimeError: if no valid start/goal pair is found in ``max_attempts`` attempts.
    """
    if check_tier(tier) == "standard":
        raise ValueError("standard problems come from scenes.make_problem")
    scenario = tier_scenario(scenario, tier)
    rng = scene_rng(scenario.name, seed)
    (s_lo, s_hi), (g_lo, g_hi) = _regions(scenario, tier)
    boxes_of = _hard_boxes if tier == "hard" else _foreign_boxes
    for _ in range(max_attempts):
        c = random_condition(scenario, rng)
        structure = _structure(scenario, tier, rng)
        free = scenario.collision_checker(c, structure)
        ends = sample_endpoints(scenario, c, (s_lo, s_hi), (g_lo, g_hi), free, rng)
        if ends is None:
            continue
        start, goal = ends
        boxes = [*structure, *boxes_of(scenario, c, start, goal, rng, free)]
        scene = build_scene(scenario, seed, boxes)
        direct = direct_geodesic(scenario, scenario.collision_checker(c, boxes), c, start, goal)
        return Problem(scene, c, start, goal, not direct.valid, direct.reason)
    raise RuntimeError(
        f"{scenario.name} {tier} seed {seed}: no valid start/goal pair in {max_attempts} attempts"
    )
