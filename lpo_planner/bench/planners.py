"""The planner benchmark: every planner row on the committed problems, one CSV row per
run.

A *row* is a registered planner with fixed options under a label (the paper's table rows):
``cbirrt2``, ``precomputed_graph``, ``latent_sampling``, ``lcbirrt``, ``lcbirrt_lpo_i{2,5,10,30}``
(LCBiRRT-LPO with LPO every 2, 5, 10, 30 Reached events) and ``ompl_rrtconnect`` (OMPL's
ProjectedStateSpace + RRTConnect). Each row plans problems ``0 .. n-1`` of a scenario's
committed set (``lpo_planner/scenarios/problem_sets``) with seeds ``0 .. K-1`` under the same time
limit; planners are built per problem by ``planning.factory.planner_for_problem`` (outside the
timing; learned rows load the shipped models). Runs go to ``runs.csv`` as they finish, so an
interrupted benchmark keeps what it measured, and ``resume=True`` continues it: the runs
already in ``runs.csv`` are kept and skipped, the others appended. All rows of one problem run
together, so per-problem comparisons stay within one sitting. ``report.py`` writes the
summaries and plots.

Usage::

    result = run_benchmark(BenchConfig(scenarios=("panda_orientation",), rows=("cbirrt2",),
                                       problems=3, time_limit_s=20.0, out_dir=Path("bench_out")))
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lpo_planner.scenarios import SCENARIO_NAMES

LPO_INTERVALS = (2, 5, 10, 30)
"""LCBiRRT-LPO check intervals of the paper's table."""
QUICK_PROBLEMS = 10
"""Problems per scenario in quick mode."""
QUICK_TIME_LIMIT_S = 5.0
"""Time limit per run in quick mode, seconds."""
DEFAULT_TIME_LIMIT_S = 60.0
"""Time limit per run in full mode, seconds (the paper used 300 s)."""


@dataclass(frozen=True)
class PlannerRow:
    """One row of the table: a registered planner with options.

    Attributes:
        label: the row's name in the CSV, tables and plots.
        planner: registry name (``planning.PLANNERS``).
        options: keyword arguments for ``planner_for_problem`` (planner options).
    """

    label: str
    planner: str
    options: tuple[tuple[str, object], ...] = ()


DEFAULT_ROWS: tuple[PlannerRow, ...] = (
    PlannerRow("cbirrt2", "cbirrt2"),
    PlannerRow("precomputed_graph", "precomputed_graph"),
    PlannerRow("latent_sampling", "latent_sampling"),
    PlannerRow("lcbirrt", "lcbirrt"),
    *(PlannerRow(f"lcbirrt_lpo_i{k}", "lcbirrt_lpo", (("interval", k),)) for k in LPO_INTERVALS),
    PlannerRow("ompl_rrtconnect", "ompl_rrtconnect"),
)
"""Every row of the paper's table plus the OMPL peer, in table order."""
EXTRA_ROWS: tuple[PlannerRow, ...] = (
    PlannerRow(
        "lcbirrt_lpo_i5_geometry", "lcbirrt_lpo", (("interval", 5), ("validity_head", "geometry"))
    ),
    PlannerRow(
        "lcbirrt_lpo_i5_memory",
        "lcbirrt_lpo",
        (("interval", 5), ("rejection_radius", 0.1), ("rejection_edges", True)),
    ),
)
"""Rows run only when named by label: LCBiRRT-LPO with the geometry validity head
(``networks.bundle.VALIDITY_HEADS``; the dual-arm model folders ship one), and with the
rejection memory (``LCBiRRTOptions.rejection_radius``)."""


def select_rows(names: Sequence[str] | None) -> tuple[PlannerRow, ...]:
    """The rows named by labels or planner names (a planner name selects all its rows, e.g.
    ``lcbirrt_lpo`` the four intervals), in table order, then the ``EXTRA_ROWS`` named; None or
    empty: every default row. Raises ValueError naming an unknown one."""
    if not names:
        return DEFAULT_ROWS
    known = {r.label for r in DEFAULT_ROWS + EXTRA_ROWS} | {r.planner for r in DEFAULT_ROWS}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(
            f"unknown planner row(s) {', '.join(unknown)}; known: "
            f"{', '.join(r.label for r in DEFAULT_ROWS + EXTRA_ROWS)} "
            "(or a planner name for all its rows)"
        )
    wanted = set(names)
    return tuple(r for r in DEFAULT_ROWS if r.label in wanted or r.planner in wanted) + tuple(
        r for r in EXTRA_ROWS if r.label in wanted
    )


@dataclass
class BenchConfig:
    """What to run.

    Attributes:
        scenarios: scenario names.
        rows: planner rows (labels or planner names, see ``select_rows``); empty: all.
        problems: problems per scenario (the first ``problems`` of the committed set).
        time_limit_s: limit of each planning call, seconds.
        seeds: seeds per problem (0 .. seeds-1).
        out_dir: output folder (created).
        models_root: models for the learned rows (None: the shipped ``models/``).
        progress: show a tqdm progress bar.
        resume: keep the runs already in ``out_dir/runs.csv`` and run only the missing ones
            (False: start a new ``runs.csv``).
        tiers: problem tiers (``scenarios.tiers.TIERS``): the standard set, the hard and the
            foreign tier; all rows of a problem run together, tier by tier.
    """

    scenarios: Sequence[str] = SCENARIO_NAMES
    rows: Sequence[str] = ()
    problems: int = 100
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    seeds: int = 1
    out_dir: Path = Path("bench_results")
    models_root: Path | None = None
    progress: bool = True
    resume: bool = False
    tiers: Sequence[str] = ("standard",)

    def __post_init__(self) -> None:
        from lpo_planner.scenarios.tiers import check_tier

        if not self.tiers:
            raise ValueError("tiers must name at least one tier")
        for tier in self.tiers:
            check_tier(tier)
        if self.problems < 1 or self.seeds < 1:
            raise ValueError(
                f"problems and seeds must be >= 1, got {self.problems} and {self.seeds}"
            )
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")
        unknown = [s for s in self.scenarios if s not in SCENARIO_NAMES]
        if unknown:
            raise ValueError(
                f"unknown scenario(s) {', '.join(unknown)}; known: {', '.join(SCENARIO_NAMES)}"
            )


@dataclass
class RunRecord:
    """One planning call (one CSV row). Times in seconds, lengths in radians; ``status`` is a
    ``PlanStatus`` value, or ``unavailable`` (the planner could not be built, e.g. a missing
    model) or ``error`` (it raised; the message has the exception)."""

    scenario: str
    problem: int
    planner: str
    seed: int
    status: str
    planning_time_s: float = 0.0
    search_time_s: float = 0.0
    check_time_s: float = 0.0
    shortcut_time_s: float = 0.0
    setup_time_s: float = 0.0
    path_length_rad: float = 0.0
    iterations: int = 0
    replans: int = 0
    moved_waypoints: int = 0
    moves_succeeded: int = 0
    tree_start: int = 0
    tree_goal: int = 0
    wall_time_s: float = 0.0
    message: str = ""
    tier: str = "standard"
    fallback: int = 0
    lazy_check_time_s: float = 0.0
    collision_time_s: float = 0.0
    collision_checks: int = 0
    projection_time_s: float = 0.0
    projections: int = 0
    network_time_s: float = 0.0
    network_queries: int = 0
    latent_edges: int = 0
    q_edges: int = 0

    @property
    def success(self) -> bool:
        return self.status == "solved"

    @property
    def search_phase_s(self) -> float:
        """Search plus its lazy path checks (the time the time split divides), seconds."""
        return self.search_time_s + self.lazy_check_time_s


CSV_COLUMNS = tuple(f.name for f in dataclasses.fields(RunRecord))
"""Columns of ``runs.csv``, in order."""
PROFILE_COLUMNS = CSV_COLUMNS[CSV_COLUMNS.index("tier") :]
"""Columns added with the tiers and the time split: a ``runs.csv`` written before them reads
with their defaults."""


@dataclass
class BenchResult:
    """What ``run_benchmark`` measured: the config, every run and the CSV's path."""

    config: BenchConfig
    records: list[RunRecord] = field(default_factory=list)
    csv_path: Path | None = None


def _check_time_limit(path: Path, time_limit_s: float, resuming: bool) -> None:
    """Record the time limit of ``runs.csv`` and the machine that ran them in ``path`` (JSON;
    ``bench-report`` states that machine); when resuming, refuse a different limit (a table
    mixing limits would mislead)."""
    from lpo_planner.bench.timing import machine_description

    if resuming and path.exists():
        recorded = json.loads(path.read_text()).get("time_limit_s")
        if recorded is not None and abs(recorded - time_limit_s) > 1e-9:
            raise ValueError(
                f"cannot resume {path.parent}: its runs used a "
                f"{recorded} s limit, not {time_limit_s} s"
            )
    record = {"time_limit_s": time_limit_s, "machine": machine_description()}
    path.write_text(json.dumps(record) + "\n")


def read_runs(path: Path) -> list[RunRecord]:
    """The runs of a ``runs.csv`` written by ``run_benchmark``. Raises ValueError naming the
    file when its columns are not ``CSV_COLUMNS``."""
    types = {f.name: f.type for f in dataclasses.fields(RunRecord)}
    cast = {"int": int, "float": float, "str": str}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        columns = tuple(reader.fieldnames or ())
        if columns not in (CSV_COLUMNS, CSV_COLUMNS[: -len(PROFILE_COLUMNS)]):
            raise ValueError(
                f"{path}: columns {reader.fieldnames} are not a benchmark's "
                f"({', '.join(CSV_COLUMNS)})"
            )
        return [RunRecord(**{k: cast[types[k]](v) for k, v in row.items()}) for row in reader]


def write_runs(path: Path, records: Sequence[RunRecord]) -> None:
    """Write ``records`` as a ``runs.csv`` (``CSV_COLUMNS``; ``read_runs`` reads it back)."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        for r in records:
            writer.writerow(dataclasses.asdict(r))


def _record(
    scenario: str, index: int, row: PlannerRow, seed: int, result, wall_s: float, tier: str
) -> RunRecord:
    """A CSV row from a ``PlanResult``."""
    trees = tuple(result.tree_sizes) + (0, 0)
    return RunRecord(
        scenario,
        index,
        row.label,
        seed,
        result.status.value,
        planning_time_s=result.planning_time_s,
        search_time_s=result.search_time_s,
        check_time_s=result.check_time_s,
        shortcut_time_s=result.shortcut_time_s,
        setup_time_s=result.setup_time_s,
        path_length_rad=result.path_length_rad if result.success else 0.0,
        iterations=result.iterations,
        replans=result.replans,
        moved_waypoints=result.moved_waypoints,
        moves_succeeded=result.moves_succeeded,
        tree_start=int(trees[0]),
        tree_goal=int(trees[1]),
        wall_time_s=wall_s,
        message=result.message.replace("\n", " ")[:300],
        tier=tier,
        fallback=int(result.fallback),
        **dataclasses.asdict(result.profile),
    )


def run_benchmark(config: BenchConfig) -> BenchResult:
    """Run every (scenario, problem, row, seed) of ``config``; write ``out_dir/runs.csv`` row by
    row. A row that cannot be built for a problem is recorded as ``unavailable``; a planner that
    raises is recorded as ``error`` and the benchmark goes on."""
    from tqdm import tqdm

    from lpo_planner.planning.factory import planner_for_problem
    from lpo_planner.scenarios.definitions import load_scenario
    from lpo_planner.scenarios.problems import load_problem, load_problem_set
    from lpo_planner.scenarios.tiers import tier_scenario

    rows = select_rows(config.rows)
    out = Path(config.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = BenchResult(config, csv_path=out / "runs.csv")
    cells = [(tier, name) for tier in config.tiers for name in config.scenarios]
    sets = {(t, n): load_problem_set(n, tier=t) for t, n in cells}
    counts = {cell: min(config.problems, len(ps)) for cell, ps in sets.items()}
    total = sum(counts.values()) * len(rows) * config.seeds
    resuming = config.resume and result.csv_path.exists()
    _check_time_limit(out / "bench_config.json", config.time_limit_s, resuming)
    done: set[tuple[str, str, int, str, int]] = set()
    if resuming:
        result.records = read_runs(result.csv_path)
        done = {(r.tier, r.scenario, r.problem, r.planner, r.seed) for r in result.records}

    def missing(cell, index: int, row: PlannerRow) -> list[int]:
        return [s for s in range(config.seeds) if (*cell, index, row.label, s) not in done]

    todo = sum(
        len(missing(cell, index, row))
        for cell in cells
        for index in range(counts[cell])
        for row in rows
    )
    with (
        open(result.csv_path, "a" if resuming else "w", newline="") as f,
        tqdm(total=total, initial=total - todo, unit="run", disable=not config.progress) as bar,
    ):
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        if not resuming:
            writer.writeheader()
        for tier, name in cells:
            scenario = tier_scenario(load_scenario(name), tier)
            for index in range(counts[tier, name]):
                if not any(missing((tier, name), index, row) for row in rows):
                    continue
                problem = load_problem(scenario, index, sets[tier, name])
                for row in rows:
                    seeds = missing((tier, name), index, row)
                    if not seeds:
                        continue
                    bar.set_description(f"{name} {tier} #{index} {row.label}")
                    try:
                        planner = planner_for_problem(
                            row.planner, scenario, problem, config.models_root, **dict(row.options)
                        )
                    except (ValueError, FileNotFoundError) as exc:
                        planner, why = None, f"{type(exc).__name__}: {exc}"
                    for seed in seeds:
                        t0 = time.perf_counter()
                        if planner is None:
                            rec = RunRecord(
                                name,
                                index,
                                row.label,
                                seed,
                                "unavailable",
                                message=why[:300],
                                tier=tier,
                            )
                        else:
                            try:
                                plan = planner.plan(
                                    problem.start,
                                    problem.goal,
                                    problem.condition,
                                    time_limit_s=config.time_limit_s,
                                    seed=seed,
                                )
                                rec = _record(
                                    name, index, row, seed, plan, time.perf_counter() - t0, tier
                                )
                            except Exception as exc:  # noqa: BLE001 (a benchmark of hours must not die on one run)
                                rec = RunRecord(
                                    name,
                                    index,
                                    row.label,
                                    seed,
                                    "error",
                                    wall_time_s=time.perf_counter() - t0,
                                    message=f"{type(exc).__name__}: {exc}"[:300],
                                    tier=tier,
                                )
                        result.records.append(rec)
                        writer.writerow(dataclasses.asdict(rec))
                        f.flush()
                        bar.set_postfix_str(f"{rec.status} {rec.planning_time_s:.2f} s")
                        bar.update(1)
    return result
