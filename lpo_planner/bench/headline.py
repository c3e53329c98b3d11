"""The headline of a benchmark: the node's learned planner against its references, per
(scenario, tier) table, with the project's targets marked met or missed.

The headline row is LCBiRRT-LPO with LPO every 5 Reached events (``HEADLINE_ROW``, the node's
``lpo_interval`` default). Its targets (``TARGETS``), each a ratio of mean planning times over the
runs both rows solved (``report.common_ratio``) or a share of its runs:

* it solves every run within the limit;
* mean time <= 0.5 x CBiRRT2's (<= 0.33 x on the hard tier) and <= 0.33 x OMPL's;
* on the dual-arm scenarios, <= 0.85 x plain LCBiRRT's (LPO's own contribution);
* the configuration-space fallback found <= 5 % of its runs' solutions.

A target whose reference row is absent, or shares no solved run with it, is left blank rather
than called met.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lpo_planner.bench.planners import RunRecord
from lpo_planner.bench.report import cells, common_ratio

HEADLINE_ROW = "lcbirrt_lpo_i5"
"""The row the targets are about (the node's default planner and interval)."""
DUAL_ARM = ("panda_dual", "panda_dual_orientation")
"""Scenarios where LPO's own contribution (against plain LCBiRRT) is a target."""
MAX_FALLBACK_SHARE = 0.05
"""Most runs the configuration-space fallback may solve, as a share of all runs."""


@dataclass(frozen=True)
class RatioTarget:
    """The headline row's mean time over a reference row's, at most ``bound`` (``hard_bound``
    on the hard tier), on ``scenarios`` (empty: every scenario)."""

    reference: str
    bound: float
    hard_bound: float | None = None
    scenarios: tuple[str, ...] = ()

    def bound_for(self, tier: str) -> float:
        return self.hard_bound if tier == "hard" and self.hard_bound is not None else self.bound

    def applies(self, scenario: str) -> bool:
        return not self.scenarios or scenario in self.scenarios


TARGETS: tuple[RatioTarget, ...] = (
    RatioTarget("cbirrt2", 0.5, hard_bound=0.33),
    RatioTarget("ompl_rrtconnect", 0.33),
    RatioTarget("lcbirrt", 0.85, scenarios=DUAL_ARM),
)
"""The ratio targets, in table order."""


@dataclass(frozen=True)
class Headline:
    """One table's headline. Times in seconds over the headline row's successes; ratios NaN
    (and ``runs`` 0) where the reference row is absent or shares no solved run."""

    scenario: str
    tier: str
    runs: int
    solved: int
    mean_time_s: float
    fallback_solved: int
    ratios: tuple[tuple[str, float, int, float], ...]
    """(reference, ratio, common solved runs, bound) per applicable target."""

    @property
    def all_solved(self) -> bool:
        return self.runs > 0 and self.solved == self.runs

    @property
    def fallback_share(self) -> float:
        return self.fallback_solved / self.runs if self.runs else float("nan")

    def missed(self) -> list[str]:
        """The targets measured and missed, in words."""
        out = []
        if not self.all_solved:
            out.append(f"solved {self.solved}/{self.runs}")
        for reference, ratio, n, bound in self.ratios:
            if n and ratio > bound:
                out.append(f"/{reference} {ratio:.2f} > {bound:g}")
        if self.fallback_share > MAX_FALLBACK_SHARE:
            out.append(f"fallback {self.fallback_share:.0%} > {MAX_FALLBACK_SHARE:.0%}")
        return out


def headlines(records: Sequence[RunRecord], row: str = HEADLINE_ROW) -> list[Headline]:
    """The headline of every (scenario, tier) table holding ``row``, in order of appearance."""
    out = []
    for mine in cells(records).values():
        own = [r for r in mine if r.planner == row]
        if not own:
            continue
        solved = [r for r in own if r.success]
        present = {r.planner for r in mine}
        ratios = []
        for target in TARGETS:
            if not target.applies(own[0].scenario) or target.reference not in present:
                continue
            ratio, n = common_ratio(mine, row, target.reference)
            ratios.append((target.reference, ratio, n, target.bound_for(own[0].tier)))
        out.append(
            Headline(
                scenario=own[0].scenario,
                tier=own[0].tier,
                runs=len(own),
                solved=len(solved),
                mean_time_s=float(np.mean([r.planning_time_s for r in solved]))
                if solved
                else float("nan"),
                fallback_solved=sum(r.fallback for r in solved),
                ratios=tuple(ratios),
            )
        )
    return out


def headline_table(records: Sequence[RunRecord], row: str = HEADLINE_ROW) -> str:
    """Markdown: per table, the headline row's success and mean time, each target's ratio
    "value (common runs)" with its bound, the fallback share, and the targets missed."""
    refs = [t.reference for t in TARGETS]
    lines = [
        "| scenario | tier | solved | mean (s) | "
        + " | ".join(f"/ {r} (bound)" for r in refs)
        + " | fallback | missed |",
        "|" + "---|" * (len(refs) + 6),
    ]
    for h in headlines(records, row):
        by_ref = {ref: (ratio, n, bound) for ref, ratio, n, bound in h.ratios}
        ratio_cells = []
        for ref in refs:
            if ref not in by_ref or not by_ref[ref][1]:
                ratio_cells.append("")
                continue
            ratio, n, bound = by_ref[ref]
            ratio_cells.append(f"{ratio:.2f} ({n}) (<= {bound:g})")
        mean = f"{h.mean_time_s:.2f}" if np.isfinite(h.mean_time_s) else ""
        lines.append(
            f"| {h.scenario} | {h.tier} | {h.solved}/{h.runs} | {mean} | "
            + " | ".join(ratio_cells)
            + f" | {h.fallback_solved}/{h.runs} | {'; '.join(h.missed()) or 'none'} |"
        )
    return "\n".join(lines) + "\n"


def overview_table(records: Sequence[RunRecord], tier: str, reference: str = "cbirrt2") -> str:
    """Markdown: one tier's rows (planners) by scenario (columns), each cell "solved/runs,
    mean s (median s), x reference" with the ratio of mean times over the runs both solved;
    empty string when the tier has no runs."""
    mine = [r for r in records if r.tier == tier]
    if not mine:
        return ""
    scenarios = list(dict.fromkeys(r.scenario for r in mine))
    labels = list(dict.fromkeys(r.planner for r in mine))
    lines = [
        "| planner | " + " | ".join(scenarios) + " |",
        "|" + "---|" * (len(scenarios) + 1),
    ]
    for label in labels:
        row = []
        for scenario in scenarios:
            cell = [r for r in mine if r.scenario == scenario]
            own = [r for r in cell if r.planner == label]
            if not own:
                row.append("")
                continue
            times = [r.planning_time_s for r in own if r.success]
            text = f"{len(times)}/{len(own)}"
            if times:
                text += f", {np.mean(times):.2f} ({np.median(times):.2f})"
                ratio, n = common_ratio(cell, label, reference)
                if label != reference and n:
                    text += f", x{ratio:.2f}"
            row.append(text)
        lines.append(f"| {label} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"
