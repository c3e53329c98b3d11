"""Paired comparison of two planner benchmark runs (two ``runs.csv`` of ``lpo-planner bench``).

Used to show that a change keeps behaviour: the same rows planned the same (scenario, problem,
seed) runs before and after it. Per scenario and row (``RowComparison``): runs in both files,
successes in each, and on the runs both solved the mean planning times, their ratio (after /
before) with a 95 % paired bootstrap interval over those runs, and mean replans. A ratio whose
interval holds 1 is a time difference within the run-to-run noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpo_planner.bench.planners import RunRecord

BOOTSTRAP_RESAMPLES = 2000
"""Resamples of the common solved runs for the ratio's interval."""


@dataclass(frozen=True)
class RowComparison:
    """One (scenario, row) of the comparison. Times in seconds over the runs both solved (NaN
    when none); ``ratio`` is after / before with its 95 % bootstrap interval ``ratio_low`` ..
    ``ratio_high``."""

    scenario: str
    row: str
    runs: int
    solved_before: int
    solved_after: int
    both_solved: int
    mean_before_s: float
    mean_after_s: float
    ratio: float
    ratio_low: float
    ratio_high: float
    replans_before: float
    replans_after: float

    @property
    def within_noise(self) -> bool:
        """Whether the interval of the time ratio holds 1."""
        return bool(self.ratio_low <= 1.0 <= self.ratio_high)


def _keyed(records: Sequence[RunRecord]) -> dict[tuple[str, str, int, int], RunRecord]:
    """Runs by (table, row, problem, seed); the table is the scenario, with its tier beyond the
    standard one (``report.cell_name``)."""
    from lpo_planner.bench.report import cell_name

    return {(cell_name(r.scenario, r.tier), r.planner, r.problem, r.seed): r for r in records}


def compare_runs(
    before: Sequence[RunRecord], after: Sequence[RunRecord], seed: int = 0
) -> list[RowComparison]:
    """Compare every (scenario, row) present in both runs on the (problem, seed) runs both hold.

    Args:
        before, after: the records of the two runs (``planners.read_runs``).
        seed: seed of the bootstrap's generator (the interval is reproducible).
    Returns:
        One ``RowComparison`` per (scenario, row), in the order of ``before``.
    """
    old, new = _keyed(before), _keyed(after)
    shared = [k for k in old if k in new]
    groups: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for scenario, row, problem, run_seed in shared:
        groups.setdefault((scenario, row), []).append((problem, run_seed))
    rng = np.random.default_rng(seed)
    out = []
    for (scenario, row), runs in groups.items():
        pairs = [(old[(scenario, row, *k)], new[(scenario, row, *k)]) for k in runs]
        both = [(a, b) for a, b in pairs if a.success and b.success]
        t_old = np.array([a.planning_time_s for a, _ in both])
        t_new = np.array([b.planning_time_s for _, b in both])
        ratio = low = high = float("nan")
        if both:
            ratio = float(t_new.mean() / t_old.mean())
            draws = rng.integers(0, len(both), (BOOTSTRAP_RESAMPLES, len(both)))
            low, high = (
                float(v)
                for v in np.percentile(t_new[draws].mean(1) / t_old[draws].mean(1), [2.5, 97.5])
            )
        out.append(
            RowComparison(
                scenario,
                row,
                len(pairs),
                sum(a.success for a, _ in pairs),
                sum(b.success for _, b in pairs),
                len(both),
                float(t_old.mean()) if both else float("nan"),
                float(t_new.mean()) if both else float("nan"),
                ratio,
                low,
                high,
                float(np.mean([a.replans for a, _ in both])) if both else float("nan"),
                float(np.mean([b.replans for _, b in both])) if both else float("nan"),
            )
        )
    return out


def comparison_table(rows: Sequence[RowComparison]) -> str:
    """A markdown table of ``compare_runs``' result."""
    lines = [
        "| scenario | row | solved before / after (of runs) | mean s before / after (both solved) "
        "| after / before (95 %) | replans before / after |",
        "|---|---|---|---|---|---|",
    ]
    for c in rows:
        lines.append(
            f"| {c.scenario} | {c.row} | {c.solved_before} / {c.solved_after} ({c.runs}) "
            f"| {c.mean_before_s:.3f} / {c.mean_after_s:.3f} ({c.both_solved}) "
            f"| {c.ratio:.2f} ({c.ratio_low:.2f}-{c.ratio_high:.2f}) "
            f"| {c.replans_before:.1f} / {c.replans_after:.1f} |"
        )
    return "\n".join(lines) + "\n"
