"""Generate the hard and foreign tiers: draw candidates, screen them, keep the ones that pass.

A candidate is ``tiers.make_tier_problem(scenario, tier, TIER_SEED_BASE[tier] + k)`` for
k = 0, 1, ... in order. The screening runs use seeds ``SCREEN_SEED`` and ``SCREEN_SEED + 1``,
never the benchmark's seeds (0 ..), so a problem is not kept for being slow under the very seed
it is benchmarked with.

* ``hard``: the direct path must collide; CBiRRT2 (seed ``SCREEN_SEED``) must *not* solve it
  within ``HARD_SCREEN_S`` (5 s: the tier's bar on CBiRRT2's time); then it must be shown
  solvable: CBiRRT2 (seed ``SCREEN_SEED + 1``), then LCBiRRT-LPO (seed ``SCREEN_SEED``), each
  within ``SOLVE_LIMIT_S`` (60 s; at most 120 s in all).
* ``foreign``: shown solvable as above, CBiRRT2 first, then LCBiRRT-LPO.

Each accepted problem is appended to ``problem_sets/<scenario>_<tier>.npz`` as it is found, and
every candidate (kept or not, with each run's status and time) to the evidence file
``problem_sets/<scenario>_<tier>.json``; a rerun continues after the last candidate recorded
there, so generation is resumable.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lpo_planner.bench.solvability import check_problem
from lpo_planner.scenarios.problems import (
    PROBLEM_SET_DIR,
    load_problem,
    load_problem_set,
    problem_set_of,
    problem_set_path,
    save_problem_set,
)
from lpo_planner.scenarios.tiers import (
    TIER_SEED_BASE,
    check_tier,
    make_tier_problem,
    tier_scenario,
)

TIER_SIZE = 50
"""Problems per scenario in a generated tier."""
SCREEN_SEED = 1000
HARD_SCREEN_S = 5.0
SOLVE_LIMIT_S = 60.0
MAX_CANDIDATES = 5000


@dataclass
class Candidate:
    """One screened candidate: its seed, whether it was kept, why not, and every run made."""

    seed: int
    accepted: bool
    reason: str
    runs: list[dict] = field(default_factory=list)


def evidence_path(scenario: str, tier: str) -> Path:
    """The screening record of a tier's problem set."""
    return PROBLEM_SET_DIR / f"{scenario}_{check_tier(tier)}.json"


def load_evidence(scenario: str, tier: str, path: Path | None = None) -> dict:
    """The screening record: ``{"scenario", "tier", "settings", "candidates": [...]}``."""
    path = path or evidence_path(scenario, tier)
    if not path.is_file():
        return {"scenario": scenario, "tier": tier, "settings": _settings(), "candidates": []}
    return json.loads(path.read_text())


def _settings() -> dict:
    return {
        "screen_seed": SCREEN_SEED,
        "hard_screen_s": HARD_SCREEN_S,
        "solve_limit_s": SOLVE_LIMIT_S,
    }


def _runs(check) -> list[dict]:
    return [asdict(a) for a in check.attempts]


def screen(scenario, tier: str, problem, models_root: Path | None = None) -> Candidate:
    """Screen one candidate problem of ``tier`` (module docstring)."""
    seed = int(problem.scene.seed)
    runs: list[dict] = []
    if tier == "hard":
        if not problem.direct_path_collides:
            return Candidate(seed, False, "direct path is free")
        quick = check_problem(
            scenario, problem, HARD_SCREEN_S, ("cbirrt2",), SCREEN_SEED, models_root
        )
        runs += _runs(quick)
        if quick.solvable:
            return Candidate(seed, False, "easy: CBiRRT2 within the screen", runs)
        order = (("cbirrt2", SCREEN_SEED + 1), ("lcbirrt_lpo", SCREEN_SEED))
    else:
        order = (("cbirrt2", SCREEN_SEED), ("lcbirrt_lpo", SCREEN_SEED))
    for planner, seed_run in order:
        check = check_problem(scenario, problem, SOLVE_LIMIT_S, (planner,), seed_run, models_root)
        runs += _runs(check)
        if check.solvable:
            return Candidate(seed, True, f"solved by {planner}", runs)
    return Candidate(seed, False, "unsolved", runs)


def generate_tier(
    scenario_name: str,
    tier: str,
    n: int = TIER_SIZE,
    models_root: Path | None = None,
    set_path: Path | None = None,
    record_path: Path | None = None,
    log: Callable[[str], None] = print,
) -> int:
    """Screen candidates until the tier has ``n`` problems (resuming from the record); returns
    the number of problems in the set."""
    from lpo_planner.scenarios.definitions import load_scenario

    if check_tier(tier) == "standard":
        raise ValueError("the standard tier is written by make-problems")
    base = load_scenario(scenario_name)
    scenario = tier_scenario(base, tier)
    set_path = Path(set_path or problem_set_path(scenario_name, tier))
    record_path = Path(record_path or evidence_path(scenario_name, tier))
    record = load_evidence(scenario_name, tier, record_path)
    problems = []
    if set_path.is_file():  # the kept problems the record lists (a stop between the two
        # writes of a candidate leaves one more in the set, which is screened again)
        stored = load_problem_set(scenario_name, set_path)
        accepted = {c["seed"] for c in record["candidates"] if c["accepted"]}
        problems = [
            load_problem(scenario, k, stored)
            for k in range(len(stored))
            if int(stored.seeds[k]) in accepted
        ]
        if len(problems) < len(stored):
            _save_set(scenario_name, problems, set_path)
    tried = len(record["candidates"])
    while len(problems) < n and tried < MAX_CANDIDATES:
        seed = TIER_SEED_BASE[tier] + tried
        tried += 1
        t0 = time.perf_counter()
        try:
            problem = make_tier_problem(base, tier, seed)
        except RuntimeError as exc:
            cand = Candidate(seed, False, f"no endpoints: {exc}")
        else:
            cand = screen(scenario, tier, problem, models_root)
        record["candidates"].append(asdict(cand))
        if cand.accepted:
            problems.append(problem)
            _save_set(scenario_name, problems, set_path)
        _write(record_path, record)
        log(
            f"{scenario_name} {tier} seed {seed}: {cand.reason} "
            f"({len(problems)}/{n} kept, {time.perf_counter() - t0:.1f} s)"
        )
    return len(problems)


def _save_set(scenario_name: str, problems: list, path: Path) -> None:
    save_problem_set(problem_set_of(scenario_name, problems, np.full(len(problems), -1)), path)


def _write(path: Path, record: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, separators=(",", ":")) + "\n")
    tmp.replace(path)
