"""The committed benchmark problem sets: 100 held-out problems per scenario.

Each set is a small compressed ``.npz`` in ``lpo_planner/problem_sets/`` holding, per problem,
its seed, condition, start, goal and random boxes; the occupancy grid and SDF are rebuilt from
the boxes on load (deterministic), which keeps the files small. Problem ``k`` of a scenario
comes from seed ``BENCHMARK_SEED_BASE + k``; training scenes never use seeds at or above
``BENCHMARK_SEED_BASE`` (``lpo_planner.data.generate``).

``lpo-planner make-problems`` rewrites the sets (``write_problem_set``); every benchmark and
the demo read them with ``load_problem_set`` / ``load_problem``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .geometry import Box
from .scenarios import SCENARIO_NAMES, Scenario
from .scene import Problem, build_scene, make_problem

BENCHMARK_SEED_BASE = 500_000
"""Seed of benchmark problem 0; training scenes use seeds below it."""
PROBLEM_SET_SIZE = 100
REPLACEMENT_OFFSET = 100_000
"""A problem whose seed fails is redrawn from seed + this offset (recorded in ``replaced``)."""
PROBLEM_SET_DIR = Path(__file__).resolve().parent / "problem_sets"


@dataclass(frozen=True)
class ProblemSet:
    """Stored problems of one scenario (arrays indexed by problem number).

    Attributes:
        scenario: scenario name.
        seeds: (P,) problem seeds.
        conditions: (P, l); starts, goals: (P, nq), radians.
        box_centres_m, box_sizes_m: (P, k, 3) random obstacles.
        direct_path_collides: (P,) bool, the direct geodesic is invalid.
        replaced: (P,) seed this problem replaced (-1 if none): a recorded replacement.
    """

    scenario: str
    seeds: np.ndarray
    conditions: np.ndarray
    starts: np.ndarray
    goals: np.ndarray
    box_centres_m: np.ndarray
    box_sizes_m: np.ndarray
    direct_path_collides: np.ndarray
    replaced: np.ndarray

    def __len__(self) -> int:
        return len(self.seeds)


def problem_set_path(scenario: str) -> Path:
    """The file of a scenario's committed problem set."""
    if scenario not in SCENARIO_NAMES:
        raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIO_NAMES)}")
    return PROBLEM_SET_DIR / f"{scenario}.npz"


def write_problem_set(scenario: Scenario, n: int = PROBLEM_SET_SIZE, path: Path | None = None, progress=None) -> ProblemSet:
    """Draw problems ``BENCHMARK_SEED_BASE + k`` for k < n and save them (compressed npz)."""
    problems, replaced = [], np.full(n, -1)
    for k in range(n):
        try:
            problems.append(make_problem(scenario, BENCHMARK_SEED_BASE + k))
        except RuntimeError:  # no valid start/goal for this seed: replace it, and record that
            replaced[k] = BENCHMARK_SEED_BASE + k
            problems.append(make_problem(scenario, BENCHMARK_SEED_BASE + REPLACEMENT_OFFSET + k))
        if progress is not None:
            progress(k + 1, n)
    k_boxes = max(len(p.scene.boxes) for p in problems)
    centres = np.zeros((n, k_boxes, 3))
    sizes = np.zeros((n, k_boxes, 3))  # size 0: no box in that slot
    for i, p in enumerate(problems):
        for j, b in enumerate(p.scene.boxes):
            centres[i, j], sizes[i, j] = b.center_m, b.size_m
    ps = ProblemSet(
        scenario.name,
        np.array([p.scene.seed for p in problems]),
        np.array([p.condition for p in problems]).reshape(n, -1),
        np.array([p.start for p in problems]),
        np.array([p.goal for p in problems]),
        centres,
        sizes,
        np.array([p.direct_path_collides for p in problems]),
        replaced,
    )
    path = path or problem_set_path(scenario.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, scenario=np.array(scenario.name), **{
        k: getattr(ps, k) for k in ("seeds", "conditions", "starts", "goals", "box_centres_m", "box_sizes_m",
                                    "direct_path_collides", "replaced")})
    tmp.replace(path)
    return ps


def load_problem_set(scenario: str, path: Path | None = None) -> ProblemSet:
    """Read a committed problem set; raises FileNotFoundError or ValueError with the reason."""
    path = Path(path) if path else problem_set_path(scenario)
    if not path.is_file():
        raise FileNotFoundError(f"problem set {path} is missing (regenerate with: lpo-planner make-problems --scenario {scenario})")
    with np.load(path) as f:
        stored = str(f["scenario"])
        if stored != scenario:
            raise ValueError(f"{path} holds problems of {stored!r}, not {scenario!r}")
        return ProblemSet(scenario, *(f[k] for k in ("seeds", "conditions", "starts", "goals", "box_centres_m",
                                                     "box_sizes_m", "direct_path_collides", "replaced")))


def load_problem(scenario: Scenario, index: int, problem_set: ProblemSet | None = None) -> Problem:
    """Problem ``index`` of the scenario's committed set, with its scene rebuilt."""
    ps = problem_set or load_problem_set(scenario.name)
    if not 0 <= index < len(ps):
        raise ValueError(f"problem index {index} is out of range: {scenario.name} has {len(ps)} problems (0..{len(ps) - 1})")
    boxes = [Box(center_m=c, size_m=s) for c, s in zip(ps.box_centres_m[index], ps.box_sizes_m[index]) if np.all(s > 0)]
    scene = build_scene(scenario, int(ps.seeds[index]), boxes)
    return Problem(scene, ps.conditions[index].copy(), ps.starts[index].copy(), ps.goals[index].copy(),
                   bool(ps.direct_path_collides[index]), "stored")
