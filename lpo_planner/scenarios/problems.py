"""The committed benchmark problem sets: 100 held-out problems per scenario.

Each set is a small compressed ``.npz`` in ``lpo_planner/scenarios/problem_sets/`` holding, per
problem, its seed, condition, start, goal and random boxes; the occupancy grid and SDF are rebuilt
from the boxes on load (deterministic), which keeps the files small. The stored arrays define a
problem: regeneration from the seed matches them within ``REGENERATION_ATOL_RAD`` only for the
scenarios of ``PORTABLE_REGENERATION`` on CPUs other than the committing one. Problem ``k`` of a
scenario comes from seed ``BENCHMARK_SEED_BASE + k``; training scenes never use seeds at or above
``BENCHMARK_SEED_BASE`` (``lpo_planner.training.generate``).

``lpo-planner make-problems`` rewrites the sets (``write_problem_set``); every benchmark and
the demo read them with ``load_problem_set`` / ``load_problem``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lpo_planner.scenarios.catalog import scenario_spec
from lpo_planner.scenarios.definitions import SCENARIO_NAMES, Scenario
from lpo_planner.scenarios.scenes import Problem, build_scene, make_problem
from lpo_planner.world.geometry import Box

BENCHMARK_SEED_BASE = 500_000
"""Seed of benchmark problem 0; training scenes use seeds below it."""
PROBLEM_SET_SIZE = 100
REGENERATION_ATOL_RAD = 1e-6
"""How closely a regenerated start or goal must match the stored one where regeneration is
portable (``PORTABLE_REGENERATION``): other CPUs differ from the committing one in the last
bits."""
PORTABLE_REGENERATION = frozenset(
    name for name in SCENARIO_NAMES if not scenario_spec(name).scenes.goal_from_start
)
"""Scenarios whose problems regenerate from their seeds within ``REGENERATION_ATOL_RAD`` on any
x86-64 CPU (on the shipped ones: ``panda_orientation``). Walking the goal from the start
(``goal_from_start``) amplifies last-bit differences into other endpoints (``scenes`` module
docstring), so those sets are defined by their stored arrays alone."""
REPLACEMENT_OFFSET = 100_000
"""A problem whose seed fails is redrawn from seed + this offset (recorded in ``replaced``)."""
PROBLEM_SET_DIR = Path(__file__).resolve().parent / "problem_sets"
REPLACEMENTS_FILE = PROBLEM_SET_DIR / "replacements.json"
"""Recorded replacements of problems no planner solved (``bench.solvability``)."""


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


ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(ProblemSet) if f.name != "scenario")
"""The arrays of a problem set file, in order."""


def problem_set_path(scenario: str, tier: str = "standard") -> Path:
    """The file of a scenario's committed problem set of ``tier`` (``tiers.TIERS``)."""
    from lpo_planner.scenarios.tiers import check_tier

    if scenario not in SCENARIO_NAMES:
        raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIO_NAMES)}")
    suffix = "" if check_tier(tier) == "standard" else f"_{tier}"
    return PROBLEM_SET_DIR / f"{scenario}{suffix}.npz"


def write_problem_set(
    scenario: Scenario,
    n: int = PROBLEM_SET_SIZE,
    path: Path | None = None,
    progress=None,
    replacements: Path = REPLACEMENTS_FILE,
) -> ProblemSet:
    """Draw problems ``BENCHMARK_SEED_BASE + k`` for k < n and save them (compressed npz);
    problems with a recorded replacement (``REPLACEMENTS_FILE``) come from its new seed."""
    problems, replaced = [], np.full(n, -1)
    redrawn = {
        r["index"]: r for r in load_replacements(replacements) if r["scenario"] == scenario.name
    }
    for k in range(n):
        if k in redrawn:  # a recorded replacement of an unsolvable problem: keep it
            replaced[k] = redrawn[k]["old_seed"]
            problems.append(make_problem(scenario, redrawn[k]["new_seed"]))
            continue
        try:
            problems.append(make_problem(scenario, BENCHMARK_SEED_BASE + k))
        except RuntimeError:  # no valid start/goal for this seed: replace it, and record that
            replaced[k] = BENCHMARK_SEED_BASE + k
            problems.append(make_problem(scenario, BENCHMARK_SEED_BASE + REPLACEMENT_OFFSET + k))
        if progress is not None:
            progress(k + 1, n)
    path = path or problem_set_path(scenario.name)
    ps = problem_set_of(scenario.name, problems, replaced)
    save_problem_set(ps, path)
    return ps


def problem_set_of(name: str, problems: list[Problem], replaced: np.ndarray) -> ProblemSet:
    """The stored arrays of ``problems`` (boxes padded with size-0 slots to the largest count)."""
    n = len(problems)
    k_boxes = max(len(p.scene.boxes) for p in problems)
    centres = np.zeros((n, k_boxes, 3))
    sizes = np.zeros((n, k_boxes, 3))  # size 0: no box in that slot
    for i, p in enumerate(problems):
        for j, b in enumerate(p.scene.boxes):
            centres[i, j], sizes[i, j] = b.center_m, b.size_m
    return ProblemSet(
        name,
        np.array([p.scene.seed for p in problems]),
        np.array([p.condition for p in problems]).reshape(n, -1),
        np.array([p.start for p in problems]),
        np.array([p.goal for p in problems]),
        centres,
        sizes,
        np.array([p.direct_path_collides for p in problems]),
        np.asarray(replaced),
    )


def save_problem_set(ps: ProblemSet, path: Path) -> None:
    """Write ``ps`` to ``path`` (compressed npz, replaced atomically)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(
        tmp,
        scenario=np.array(ps.scenario),
        **{k: getattr(ps, k) for k in ARRAY_FIELDS},
    )
    tmp.replace(path)


def replace_problems(
    ps: ProblemSet,
    new: dict[int, Problem],
    original_seeds: dict[int, int],
    path: Path | None = None,
) -> ProblemSet:
    """``ps`` with problem ``k`` replaced by ``new[k]`` (its ``replaced`` entry set to
    ``original_seeds[k]``), saved to ``path`` (default: the committed set). Returns the new set."""
    from lpo_planner.scenarios.definitions import load_scenario

    scenario = load_scenario(ps.scenario)
    problems = [new[k] if k in new else load_problem(scenario, k, ps) for k in range(len(ps))]
    replaced = ps.replaced.copy()
    for k, seed in original_seeds.items():
        replaced[k] = seed
    out = problem_set_of(ps.scenario, problems, replaced)
    save_problem_set(out, Path(path) if path else problem_set_path(ps.scenario))
    return out


def load_replacements(path: Path = REPLACEMENTS_FILE) -> list[dict]:
    """The recorded problem replacements (dicts with scenario, index, old_seed, new_seed, reason
    and the evidence); empty when none were made."""
    import json

    return json.loads(path.read_text()) if path.is_file() else []


def load_problem_set(
    scenario: str, path: Path | None = None, tier: str = "standard"
) -> ProblemSet:
    """Read a committed problem set (of ``tier`` unless ``path`` is given); raises
    FileNotFoundError or ValueError with the reason."""
    path = Path(path) if path else problem_set_path(scenario, tier)
    if not path.is_file():
        command = "make-problems" if tier == "standard" else f"make-tier --tier {tier}"
        raise FileNotFoundError(
            f"problem set {path} is missing "
            f"(regenerate with: lpo-planner {command} --scenario {scenario})"
        )
    with np.load(path) as f:
        stored = str(f["scenario"])
        if stored != scenario:
            raise ValueError(f"{path} holds problems of {stored!r}, not {scenario!r}")
        return ProblemSet(
            scenario,
            *(f[k] for k in ARRAY_FIELDS),
        )


def load_problem(scenario: Scenario, index: int, problem_set: ProblemSet | None = None) -> Problem:
    """Problem ``index`` of the scenario's committed set, with its scene rebuilt."""
    ps = problem_set or load_problem_set(scenario.name)
    if not 0 <= index < len(ps):
        raise ValueError(
            f"problem index {index} is out of range: "
            f"{scenario.name} has {len(ps)} problems (0..{len(ps) - 1})"
        )
    boxes = [
        Box(center_m=c, size_m=s)
        for c, s in zip(ps.box_centres_m[index], ps.box_sizes_m[index])
        if np.all(s > 0)
    ]
    scene = build_scene(scenario, int(ps.seeds[index]), boxes)
    return Problem(
        scene,
        ps.conditions[index].copy(),
        ps.starts[index].copy(),
        ps.goals[index].copy(),
        bool(ps.direct_path_collides[index]),
        "stored",
    )
