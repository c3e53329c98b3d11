"""Summaries of a planner benchmark: the paper's table per scenario (markdown) and its Fig. 6
search/check time split (PNG), with the machine and the git commit.

Per row and scenario (``RowSummary``): runs, success rate, planning time over successes (mean,
sample standard deviation, median), mean search and check time over successes, mean path length,
and the LPO statistics: replans, waypoints moved, move success rate (moves that reached a valid
configuration / waypoints moved) and replans avoided (the plain ``lcbirrt`` row's mean replans
minus this row's, on the same runs' problems; blank without an ``lcbirrt`` row).
"""

from __future__ import annotations

import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lpo_planner.bench.planners import BenchResult, RunRecord


@dataclass
class RowSummary:
    """One row of a scenario's table. Times in seconds (over successful runs; NaN without any),
    lengths in radians, counts as means per run."""

    label: str
    runs: int
    successes: int
    mean_time_s: float
    std_time_s: float
    median_time_s: float
    mean_search_s: float
    mean_check_s: float
    mean_path_length_rad: float
    mean_replans: float
    mean_moved_waypoints: float
    move_success_rate: float
    replans_avoided: float = float("nan")

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else 0.0


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def summarize_row(label: str, records: Sequence[RunRecord]) -> RowSummary:
    """The summary of one row's runs in one scenario."""
    ok = [r for r in records if r.success]
    times = [r.planning_time_s for r in ok]
    if len(times) > 1:
        std = float(np.std(times, ddof=1))
    else:
        std = 0.0 if times else float("nan")
    moved = sum(r.moved_waypoints for r in records)
    return RowSummary(
        label=label,
        runs=len(records),
        successes=len(ok),
        mean_time_s=_mean(times),
        std_time_s=std,
        median_time_s=float(np.median(times)) if times else float("nan"),
        mean_search_s=_mean([r.search_time_s for r in ok]),
        mean_check_s=_mean([r.check_time_s for r in ok]),
        mean_path_length_rad=_mean([r.path_length_rad for r in ok]),
        mean_replans=_mean([r.replans for r in records]),
        mean_moved_waypoints=_mean([r.moved_waypoints for r in records]),
        move_success_rate=sum(r.moves_succeeded for r in records) / moved
        if moved
        else float("nan"),
    )


def cell_name(scenario: str, tier: str) -> str:
    """The name of a (scenario, tier) table: the scenario, ``_<tier>`` beyond the standard."""
    return scenario if tier == "standard" else f"{scenario}_{tier}"


def cells(records: Sequence[RunRecord]) -> dict[str, list[RunRecord]]:
    """The records per (scenario, tier) table (``cell_name``), in the order they first appear."""
    out: dict[str, list[RunRecord]] = {}
    for r in records:
        out.setdefault(cell_name(r.scenario, r.tier), []).append(r)
    return out


def summarize(records: Sequence[RunRecord]) -> dict[str, list[RowSummary]]:
    """Row summaries per (scenario, tier) table (``cell_name``), rows in the order they first
    appear."""
    out: dict[str, list[RowSummary]] = {}
    for scenario, mine in cells(records).items():
        rows = [
            summarize_row(label, [r for r in mine if r.planner == label])
            for label in dict.fromkeys(r.planner for r in mine)
        ]
        plain = next((s for s in rows if s.label == "lcbirrt"), None)
        for s in rows:
            if plain is not None and s.label.startswith("lcbirrt_lpo"):
                s.replans_avoided = plain.mean_replans - s.mean_replans
        out[scenario] = rows
    return out


RATIO_REFERENCES = ("cbirrt2", "lcbirrt", "ompl_rrtconnect")
"""Rows every other row is compared with in the ratio table (when present)."""


def common_ratio(records: Sequence[RunRecord], label: str, reference: str) -> tuple[float, int]:
    """Mean planning time of ``label`` over that of ``reference`` on the (problem, seed) runs
    both solved, and how many those are; (NaN, 0) without any."""

    def solved(name: str) -> dict[tuple[int, int], float]:
        return {
            (r.problem, r.seed): r.planning_time_s
            for r in records
            if r.planner == name and r.success
        }

    mine, ref = solved(label), solved(reference)
    both = sorted(mine.keys() & ref.keys())
    if not both:
        return float("nan"), 0
    return float(np.mean([mine[k] for k in both]) / np.mean([ref[k] for k in both])), len(both)


def ratio_table(records: Sequence[RunRecord]) -> str:
    """One scenario's ratios of mean planning times on common successes (same run): every row
    against each present reference row (``RATIO_REFERENCES``); cells "ratio (runs)"."""
    labels = list(dict.fromkeys(r.planner for r in records))
    refs = [ref for ref in RATIO_REFERENCES if ref in labels]
    if not refs:
        return ""
    lines = [
        "| planner | " + " | ".join(f"/ {ref}" for ref in refs) + " |",
        "|" + "---|" * (len(refs) + 1),
    ]
    for label in labels:
        cells = []
        for ref in refs:
            ratio, n = common_ratio(records, label, ref) if label != ref else (float("nan"), 0)
            cells.append(f"{ratio:.2f} ({n})" if n else "")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


SPLIT_HEADER = (
    "planner",
    "search + lazy checks (s)",
    "networks",
    "projections",
    "exact checks",
    "other search",
    "post-processing (s)",
    "nodes",
    "exact checks (n)",
    "projections (n)",
    "network batches",
    "replans",
    "LPO moves",
    "fallback solutions",
    "latent path edges",
)
"""Columns of the time split table."""


def _share(part: float, whole: float) -> str:
    return f"{part / whole:.0%}" if whole > 0 else ""


def split_table(records: Sequence[RunRecord]) -> str:
    """Where each row's time goes on one table's successful runs (means per run): the search and
    its lazy checks split into network queries, projections, exact Coal checks and the rest
    (shares of it), the post-processing (verification, shortcutting, timing), the counts, the
    share of solutions the configuration-space fallback found, and the share of the found
    paths' edges that came from latent steps (runs without the fallback)."""
    lines = ["| " + " | ".join(SPLIT_HEADER) + " |", "|" + "---|" * len(SPLIT_HEADER)]
    for label in dict.fromkeys(r.planner for r in records):
        ok = [r for r in records if r.planner == label and r.success]
        if not ok:
            continue
        search = _mean([r.search_phase_s for r in ok])
        parts = [
            _mean([getattr(r, f) for r in ok])
            for f in ("network_time_s", "projection_time_s", "collision_time_s")
        ]
        own = [r for r in ok if not r.fallback]
        latent = sum(r.latent_edges for r in own)
        edges = latent + sum(r.q_edges for r in own)
        cells_ = (
            label,
            _fmt(search),
            *(_share(x, search) for x in parts),
            _share(search - sum(parts), search),
            _fmt(_mean([r.planning_time_s - r.search_phase_s for r in ok])),
            _fmt(_mean([r.tree_start + r.tree_goal for r in ok]), 0),
            _fmt(_mean([r.collision_checks for r in ok]), 0),
            _fmt(_mean([r.projections for r in ok]), 0),
            _fmt(_mean([r.network_queries for r in ok]), 0),
            _fmt(_mean([r.replans for r in ok]), 1),
            _fmt(_mean([r.moved_waypoints for r in ok]), 1),
            f"{sum(r.fallback for r in ok)}/{len(ok)}",
            _share(latent, edges),
        )
        lines.append("| " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


def git_commit(repo: Path | None = None) -> str:
    """The short commit of the repository holding this package, ``-dirty`` when tracked files
    differ from it; ``unknown`` outside git."""
    repo = repo or Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=repo,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "diff", "--quiet", "HEAD"],
            cwd=repo,
            capture_output=True,
            timeout=10,
            check=False,
        ).returncode
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def _fmt(value: float, digits: int = 3) -> str:
    return "" if not np.isfinite(value) else f"{value:.{digits}f}"


TABLE_HEADER = (
    "planner",
    "runs",
    "success",
    "mean +- std (s)",
    "median (s)",
    "search (s)",
    "check (s)",
    "path (rad)",
    "replans",
    "moved waypoints",
    "move success",
    "replans avoided",
)
"""Columns of a scenario's markdown table."""


def markdown_table(rows: Sequence[RowSummary]) -> str:
    """The scenario's table (times over successful runs)."""
    lines = ["| " + " | ".join(TABLE_HEADER) + " |", "|" + "---|" * len(TABLE_HEADER)]
    for s in rows:
        timing = f"{_fmt(s.mean_time_s)} +- {_fmt(s.std_time_s)}" if s.successes else ""
        cells = (
            s.label,
            str(s.runs),
            f"{s.success_rate:.0%}",
            timing,
            _fmt(s.median_time_s),
            _fmt(s.mean_search_s),
            _fmt(s.mean_check_s),
            _fmt(s.mean_path_length_rad, 2),
            _fmt(s.mean_replans, 1),
            _fmt(s.mean_moved_waypoints, 1),
            f"{s.move_success_rate:.0%}" if np.isfinite(s.move_success_rate) else "",
            _fmt(s.replans_avoided, 1),
        )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_time_split(scenario: str, rows: Sequence[RowSummary], path: Path) -> None:
    """Horizontal stacked bars of mean search and check time (s) over successful runs per row
    (the paper's Fig. 6), written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [s.label for s in rows]
    search = np.nan_to_num([s.mean_search_s for s in rows])
    check = np.nan_to_num([s.mean_check_s for s in rows])
    fig, ax = plt.subplots(figsize=(7.0, 0.45 * len(rows) + 1.8))
    y = np.arange(len(rows))
    ax.barh(y, search, color="tab:blue", label="path search")
    ax.barh(y, check, left=search, color="tab:orange", label="path check")
    for k, s in enumerate(rows):
        ax.text(search[k] + check[k], k, f" {s.success_rate:.0%}", va="center", fontsize=8)
    ax.set_yticks(y, labels)
    ax.invert_yaxis()
    ax.set_xlabel("mean time over successful runs (s); label: success rate")
    ax.set_xlim(0.0, 1.15 * max(float((search + check).max(initial=0.0)), 1e-3))
    ax.set_title(f"{scenario}: search / check time split")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.08), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_reports(result: BenchResult, machine: str, commit: str | None = None) -> list[Path]:
    """Write ``<scenario>.md`` and ``<scenario>_time_split.png`` per scenario into the result's
    out folder; returns the paths written."""
    cfg = result.config
    out = Path(cfg.out_dir)
    commit = commit or git_commit()
    written: list[Path] = []
    by_cell = cells(result.records)
    for scenario, rows in summarize(result.records).items():
        md = out / f"{scenario}.md"
        md.write_text(
            f"# {scenario}\n\n"
            f"- machine: {machine}\n- commit: {commit}\n"
            f"- problems: the first {cfg.problems} of the tier's committed set (all of it "
            "where it holds fewer), "
            f"seeds per problem: {cfg.seeds}, "
            f"time limit: {cfg.time_limit_s:g} s\n"
            "- times: planning = search + check + shortcut/timing, over successful runs; "
            "replans, moved waypoints: mean per run\n\n"
            + markdown_table(rows)
            + (
                "\nRatios of mean planning times on the runs both rows solved "
                "(runs in brackets):\n\n"
            )
            + ratio_table(by_cell[scenario])
            + "\nTime split and counts (means over successful runs):\n\n"
            + split_table(by_cell[scenario])
        )
        png = out / f"{scenario}_time_split.png"
        plot_time_split(scenario, rows, png)
        written += [md, png]
    return written
