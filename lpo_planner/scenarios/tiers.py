"""Benchmark tiers: the standard problems, a hard tier and a foreign tier per scenario.

* ``standard``: ``scenes.make_problem`` (the generator the training scenes come from), seeds
  ``BENCHMARK_SEED_BASE + k``.
* ``hard``: narrow passages on held-out seeds (``TIER_SEED_BASE["hard"] + k``), with the
  scenario's fixtures, from the file's ``tiers.hard``: first its ``structure`` (boxes, boards at
  a random height, panels with one random window), then the endpoints (in its regions, else the
  scenes'), then ``boxes`` boxes (edges in ``box_edge_m``) centred within 8 cm of the held point's
  positions along the direct geodesic (fractions 0.15-0.85), walling off the direct motion with
  gaps between them. Shipped single arm: a second board 40 cm above the shelf's and a front
  panel with one window on each compartment, the cup going from deep under the lower board into
  the upper compartment; dual arm: a board over each table, the tray starting under one and
  ending under the other. A problem is kept only when screening runs show it hard and solvable
  (``bench.tier_generation``).
* ``foreign``: a generator the networks never saw in training: no fixtures (also absent from the
  occupancy grid), 0-6 boxes of 3-30 cm anywhere in the file's ``tiers.foreign.reach_m``, and
  20-60 (``CLUTTER_CELLS``) cubes of one grid cell (sensor-like speckle), with the file's own
  endpoint regions.

Every tier's problem is a ``scenes.Problem`` and its set is stored like the standard one
(``problems.save_problem_set``, ``problem_set_path(scenario, tier)``); planners and scenes of a
tier use ``tier_scenario(scenario, tier)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lpo_planner.scenarios.definitions import Scenario
from lpo_planner.scenarios.scenes import (
    Problem,
    build_scene,
    direct_geodesic,
    held_point,
    held_point_of_pose,
    random_condition,
    region,
    sample_endpoints,
    scene_rng,
)
from lpo_planner.scenarios.spec import BoardSpec, BoxSpec, WindowPanelSpec
from lpo_planner.world.geometry import Box

TIERS = ("standard", "hard", "foreign")
"""The benchmark tiers, in table order."""
TIER_SEED_BASE = {"standard": 500_000, "hard": 700_000, "foreign": 800_000}
"""Seed of problem 0 of each tier; training scenes use seeds below 500,000."""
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


def _regions(scenario: Scenario, tier: str):
    """(start lo, hi), (goal lo, hi) of the held point on a tier, metres."""
    spec = scenario.spec
    if tier == "foreign":
        return region(spec.foreign.start_region_m), region(spec.foreign.goal_region_m)
    start, goal = spec.scenes.start_region_m, spec.scenes.goal_region_m
    if tier == "hard":
        start = spec.hard.start_region_m or start
        goal = spec.hard.goal_region_m or goal
    return region(start), region(goal)


def _held_positions(scenario: Scenario, c: np.ndarray, walk: np.ndarray) -> np.ndarray:
    """Held point along a walk of configurations, (k, 3) metres."""
    of = held_point_of_pose if scenario.holds_tray else held_point
    return np.array([of(scenario, q, c) for q in walk])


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
    """Boxes of a tier present before the endpoints are drawn: on the hard tier, the file's
    ``tiers.hard.structure`` in order (each item draws its random values in turn)."""
    if tier != "hard":
        return []
    boxes: list[Box] = []
    for item in scenario.spec.hard.structure:
        if isinstance(item, BoxSpec):
            boxes.append(Box(center_m=item.center_m, size_m=item.size_m))
        elif isinstance(item, BoardSpec):
            centre = (*item.center_xy_m, rng.uniform(*item.z_range_m))
            boxes.append(Box(center_m=centre, size_m=item.size_m))
        elif isinstance(item, WindowPanelSpec):
            size = tuple(rng.uniform(*r) for r in item.window_size_m)
            centre = tuple(rng.uniform(*r) for r in item.window_centre_m)
            boxes += _window_panel(item.axis, item.at_m, item.lower_m, item.upper_m, centre, size)
    return boxes


def _hard_boxes(scenario, c, start, goal, rng, free) -> list[Box]:
    walk = direct_geodesic(scenario, free, c, start, goal).waypoints
    points = _held_positions(scenario, c, walk)
    boxes: list[Box] = []
    hard = scenario.spec.hard
    for _ in range(hard.boxes):
        for _ in range(50):
            t = rng.uniform(0.15, 0.85)
            centre = points[int(t * (len(points) - 1))] + rng.uniform(-0.08, 0.08, 3)
            box = Box(center_m=centre, size_m=rng.uniform(*hard.box_edge_m, 3))
            if _keep(scenario, c, box, start, goal, ()):
                boxes.append(box)
                break
    return boxes


def _foreign_boxes(scenario, c, start, goal, rng, free) -> list[Box]:
    lo, hi = region(scenario.spec.foreign.reach_m)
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
