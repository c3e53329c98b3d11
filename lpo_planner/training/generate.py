"""Generate one scenario's data set on all cores: manifold set, scenes, distance-label inputs.

``lpo-planner generate`` (``generate``) writes, per scenario, into ``OUT/<scenario>/``
(paper section V-B):

``manifold.npz``
    ``q`` (N, nq) float64 radians, ``c`` (N, l) float64: on-manifold (||h(q, c)|| <= 1e-4),
    inside the joint limits, free of self collision (robot + held object, no obstacles); 10
    samples per random condition. Plus ``scenario``, ``seed``, ``size``,
    ``samples_per_condition``, ``tolerance``.
``scenes/train_XXXX.npz``, ``scenes/test_XXXX.npz``
    One scene each (``scenarios.scenes.make_problem`` of ``train_scene_seed(i, seed)`` or
    ``test_scene_seed(i, seed)``): the random boxes (``box_centers_m``, ``box_sizes_m``, (k, 3);
    the scenario's fixed boxes are not repeated), the 32^3 occupancy (``occupancy_bits``:
    ``np.packbits`` of the C-order flattened bool grid), the SDF (``sdf_m``, float32), the grid
    (``grid_origin_m``, ``grid_resolution_m``), and the distance-label inputs ``label_q`` (n, nq),
    ``label_c`` (n, l), ``label_d`` (n,) metres: the colliding rows (d < 0) first, then the free
    ones. Test scenes also hold the problem: ``condition``, ``start``, ``goal``.
``metadata.json``
    Arguments, code version, timings and counts of the last run.

How:

* Manifold set (paper section V-B): for each condition c drawn uniformly within its bounds,
  uniform random q inside the joint limits are projected by paper eq. (1) (tolerance 1e-4,
  up to 500 Newton steps, as the reference does for data) until 10 of them converge inside the
  joint limits and free of self collision (robot + held object; no obstacles, not even the
  scenario's fixed shelf or tables). A condition that gives fewer than 10 in
  ``MAX_ATTEMPTS_PER_SAMPLE * 10`` projections is dropped and redrawn (counted in the metadata).
  q is stored in float64: rounding to float32 moves it by up to 6e-8 rad per joint, enough to
  push ||h|| past the 1e-4 it was projected to.
* Scenes: ``scenarios.scenes.make_problem(scenario, seed)``; training seeds
  ``train_scene_seed(i, seed)`` (their start and goal are not stored), test seeds
  ``test_scene_seed(i, seed)``; the two ranges never meet, and different ``--seed`` values never
  share a scene seed.
* Distance-label inputs (the paper's labels, section V-B): per scene, batches of
  uniform random q (with a random c per sample in the dual-arm scenarios) are projected as
  above (several batches drawn ahead and projected in one stacked call,
  ``constraints.project_rows``, then used batch by batch); for the converged ones d_min = min
  over the envelope spheres (robot + held object) of (SDF at the centre - radius) is computed
  in one batch (``Scenario.envelope_torch`` in float64,
  ``SignedDistanceField.envelope_min_distance`` on the float64 SDF of ``scene.build_scene``);
  a sample is kept while its class (colliding d < 0, free d >= 0) still needs samples and it
  is free of self collision. After ``labels_per_class * MAX_LABEL_ATTEMPTS_PER_LABEL``
  projections a scene keeps what it has (counted in the file and the metadata).

Every unit of work (a manifold chunk of ``CONDITIONS_PER_CHUNK`` conditions, a scene) draws from
its own generator seeded with (scenario index, seed, tag, index), so the data depend on the seed
only, not on the number of workers, where they run or the order they finish in. The units run
in worker processes of this machine or, with ``--ray``, as Ray tasks on a cluster
(``executors``); either way the workers return their results and the driver writes every file.
Files are written to a temporary name and renamed (``os.replace``): an interrupted run leaves
only complete files, and the next run skips them.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lpo_planner.kinematics.constraints import project, project_rows
from lpo_planner.scenarios.definitions import SCENARIO_NAMES, Scenario, load_scenario
from lpo_planner.scenarios.problems import BENCHMARK_SEED_BASE, REPLACEMENT_OFFSET
from lpo_planner.training.executors import ProcessExecutor, RayExecutor
from lpo_planner.training.look_ahead import units_ahead
from lpo_planner.world.collision import CollisionChecker
from lpo_planner.world.geometry import Box
from lpo_planner.world.sdf import SignedDistanceField

TOLERANCE = 1e-4
"""Projection tolerance on ||h(q, c)|| (m and rad mixed, as the reference)."""
SAMPLES_PER_CONDITION = 10
"""Manifold samples drawn per random condition (reference)."""
CONDITIONS_PER_CHUNK = 10
"""Conditions per manifold unit of work (100 samples: seconds of work, not minutes)."""
MAX_ATTEMPTS_PER_SAMPLE = 50
"""A manifold condition is redrawn after 50 projections per wanted sample (far more than the
share of projections that converge needs, even for the closed chain + level)."""
MAX_CONDITION_REDRAWS = 100
"""A manifold chunk gives up (RuntimeError) after this many dropped conditions."""
LABELS_PER_CLASS = 100
"""Colliding and free distance labels per scene (paper: 100 + 100)."""
MAX_LABEL_ATTEMPTS_PER_LABEL = 100
"""Label projections allowed per scene, per wanted label of one class (10,000 for 100): about
5x what the hardest scenario needs on average (1 colliding label per 20 projections)."""
LABEL_BATCH = 32
"""Projections per label batch (their d_min is computed in one torch call)."""
LABEL_BATCHES_AHEAD = 8
"""Label batches projected in one stacked call at most (256 rows: enough for the stacked
projection's fixed cost to pay off on the dual arm)."""
TRAIN_SEED_STRIDE = 1_000_000
"""Scene seeds of ``--seed k`` lie in [k * 1e6, (k + 1) * 1e6)."""
TEST_SEED_OFFSET = BENCHMARK_SEED_BASE
"""Test scene seeds start here (500,000) within a ``--seed`` block; training seeds stay below
it. With ``--seed 0`` the test scenes are the committed benchmark problems (``problems.py``),
including its replacement rule for a seed without a valid start/goal pair."""
MAX_SCENES = TEST_SEED_OFFSET
"""Most training scenes, so that training seeds stay below the test seeds."""
MAX_TEST_SCENES = REPLACEMENT_OFFSET
"""Most test scenes, so that test seeds and their replacements stay inside their block."""

_MANIFOLD_TAG = 1002
_LABEL_TAG = 1001
FORMAT_VERSION = 1


def train_scene_seed(i: int, base_seed: int = 0) -> int:
    """The ``make_problem`` seed of training scene ``i`` for ``--seed base_seed``."""
    return int(base_seed) * TRAIN_SEED_STRIDE + int(i)


def test_scene_seed(i: int, base_seed: int = 0) -> int:
    """The ``make_problem`` seed of test scene (benchmark problem) ``i`` for
    ``--seed base_seed``."""
    return int(base_seed) * TRAIN_SEED_STRIDE + TEST_SEED_OFFSET + int(i)


test_scene_seed.__test__ = False  # not a pytest test, whatever its name


# ------------------------------------------------------------------------------ configuration


def default_workers() -> int:
    """The cores this process may run on (``os.cpu_count()`` where affinity is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class GenerateConfig:
    """What to generate.

    Attributes:
        scenario: one of ``SCENARIO_NAMES``.
        out_dir: output folder; files go to ``out_dir / scenario``.
        size: manifold configurations (paper: 10,000).
        scenes: training scenes (paper: 500).
        test_scenes: test scenes, the benchmark problems (paper: 100).
        seed: base seed (>= 0); scene seeds are ``train_scene_seed`` / ``test_scene_seed``.
        workers: worker processes (default: every core).
        labels_per_class: colliding and free distance labels per scene (paper: 100 each); tests
            use fewer, since a label costs up to 50 ms of projection in the hardest scenario.
        progress: show tqdm progress bars (on stderr).
        ray: run the units of work as Ray tasks (``executors.RayExecutor``) instead of worker
            processes; the same seed gives the same data either way.
        ray_address: the Ray cluster's address (``ray start --head`` prints it; ``auto``: the
            cluster of this machine); None: a local Ray instance of ``workers`` CPUs.
    """

    scenario: str
    out_dir: Path
    size: int = 10_000
    scenes: int = 500
    test_scenes: int = 100
    seed: int = 0
    workers: int = field(default_factory=default_workers)
    labels_per_class: int = LABELS_PER_CLASS
    progress: bool = True
    ray: bool = False
    ray_address: str | None = None

    def validate(self) -> None:
        """Raise ValueError naming the first bad argument (nothing is touched on disk)."""
        if self.scenario not in SCENARIO_NAMES:
            raise ValueError(
                f"unknown scenario {self.scenario!r}; known: {', '.join(SCENARIO_NAMES)}"
            )
        for name in ("size", "scenes", "test_scenes", "workers", "labels_per_class", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be an integer, got {value!r}")
        for name in ("size", "scenes", "test_scenes", "labels_per_class"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.ray_address is not None and not self.ray:
            raise ValueError("ray_address is given but ray is off")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        for name, most in (("scenes", MAX_SCENES), ("test_scenes", MAX_TEST_SCENES)):
            if getattr(self, name) > most:
                raise ValueError(
                    f"{name} must be <= {most} (scene seed ranges), got {getattr(self, name)}"
                )
        out = Path(self.out_dir)
        for path in (out, out / self.scenario, out / self.scenario / "scenes"):
            if path.exists() and not path.is_dir():
                raise ValueError(f"output folder {str(path)!r} exists and is not a folder")


@dataclass(frozen=True)
class DistanceLabels:
    """Distance-label inputs of one scene.

    Attributes:
        q: configurations (n, nq), radians; the colliding ones first.
        c: their conditions (n, l).
        d: d_min (n,), metres; negative = the envelope penetrates an obstacle.
        n_colliding, n_free: rows with d < 0 and d >= 0 (each <= the number asked for).
        attempts: projections run.
        converged: projections that reached the manifold inside the joint limits.
        self_colliding: converged samples of a needed class rejected for self collision.
    """

    q: np.ndarray
    c: np.ndarray
    d: np.ndarray
    n_colliding: int
    n_free: int
    attempts: int
    converged: int
    self_colliding: int


@dataclass(frozen=True)
class SceneRecord:
    """One scene file, decoded (``load_scene_file``).

    Attributes:
        scenario, kind ("train" or "test"), index, seed: which scene (``seed`` feeds
            ``scene.make_problem`` / ``scene.build_scene``).
        boxes: the random obstacles (the fixed ones are ``Scenario.fixed_boxes``).
        occupancy: bool (32, 32, 32), fixed + random boxes.
        sdf_m: float32 (32, 32, 32), metres.
        label_q, label_c, label_d: distance-label inputs, see ``DistanceLabels``.
        condition, start, goal: the benchmark problem (test scenes; None for training scenes).
    """

    scenario: str
    kind: str
    index: int
    seed: int
    boxes: tuple[Box, ...]
    occupancy: np.ndarray
    sdf_m: np.ndarray
    label_q: np.ndarray
    label_c: np.ndarray
    label_d: np.ndarray
    condition: np.ndarray | None
    start: np.ndarray | None
    goal: np.ndarray | None


@dataclass
class GenerateResult:
    """What a ``generate`` run did.

    Attributes:
        out_dir: ``config.out_dir / scenario``.
        manifold_written: False when a complete ``manifold.npz`` was already there.
        scenes_written, scenes_skipped: scene files written now / found complete.
        failed_scenes: "train_0007: reason" for scenes whose problem could not be drawn.
        short_scenes: scene names with fewer labels than asked for (the cap was reached).
        timings_s: seconds per phase ("manifold", "scenes", "total") of this run.
        metadata: the contents written to ``metadata.json``.
    """

    out_dir: Path
    manifold_written: bool
    scenes_written: int
    scenes_skipped: int
    failed_scenes: list[str]
    short_scenes: list[str]
    timings_s: dict[str, float]
    metadata: dict

    @property
    def success(self) -> bool:
        """Every scene file exists."""
        return not self.failed_scenes


# ------------------------------------------------------------------------------ sampling


def _scenario_index(scenario: Scenario) -> int:
    """The scenario's random stream (its file's ``seed_stream``; the data's ``scenario_index``)."""
    return scenario.spec.seed_stream


def _random_conditions(scenario: Scenario, rng: np.random.Generator, n: int) -> np.ndarray:
    """n conditions uniform within the bounds, shape (n, l) (l = 0: no draw at all)."""
    con = scenario.constraint
    if scenario.condition_dim == 0:
        return np.zeros((n, 0))
    return rng.uniform(con.condition_lower, con.condition_upper, size=(n, scenario.condition_dim))


def self_collision_checker(scenario: Scenario, c: np.ndarray) -> CollisionChecker:
    """A checker of the robot and its held object for condition c, with no environment."""
    return CollisionChecker(scenario.robot, scenario.attached_objects(c))


def _project(scenario: Scenario, q0: np.ndarray, c: np.ndarray) -> np.ndarray | None:
    """The projection of q0 (paper eq. 1) when it converges inside the joint limits, else None."""
    res = project(
        scenario.constraint,
        q0,
        c,
        tolerance=TOLERANCE,
        max_iterations=scenario.label_max_iterations,
        validate=False,
    )
    if res.converged and scenario.robot.within_limits(res.q):
        return res.q
    return None


def _project_many(scenario: Scenario, q0: np.ndarray, c: np.ndarray) -> list[np.ndarray | None]:
    """``_project`` of every row of q0 (n, nq) with c (n, l), stacked (``project_rows``)."""
    res = project_rows(
        scenario.constraint,
        q0,
        c,
        tolerance=TOLERANCE,
        max_iterations=scenario.label_max_iterations,
    )
    robot = scenario.robot
    return [q if ok and robot.within_limits(q) else None for q, ok in zip(res.q, res.converged)]


def sample_manifold_chunk(
    scenario: Scenario,
    seed: int,
    chunk: int,
    n_samples: int,
    per_condition: int = SAMPLES_PER_CONDITION,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Manifold samples of one unit of work, deterministic in (scenario, seed, chunk).

    Args:
        scenario: the scenario.
        seed: base seed.
        chunk: index of the unit of work.
        n_samples: samples wanted, <= CONDITIONS_PER_CHUNK * per_condition.
        per_condition: samples per random condition (the last group may be smaller).

    Returns:
        q (n_samples, nq) float64, c (n_samples, l), and counts (attempts, redrawn conditions).
    """
    rng = np.random.default_rng(
        [_scenario_index(scenario), int(seed), _MANIFOLD_TAG, int(chunk) + 1]
    )
    robot = scenario.robot
    qs: list[np.ndarray] = []
    cs: list[np.ndarray] = []
    attempts = redrawn = 0
    cached = (
        self_collision_checker(scenario, scenario.constraint.default_condition)
        if scenario.condition_dim == 0
        else None
    )
    while len(qs) < n_samples:
        c = _random_conditions(scenario, rng, 1)[0]
        wanted = min(per_condition, n_samples - len(qs))
        checker = cached if cached is not None else self_collision_checker(scenario, c)
        got: list[np.ndarray] = []
        for _ in range(MAX_ATTEMPTS_PER_SAMPLE * wanted):
            attempts += 1
            q = _project(scenario, robot.random_configurations(rng, 1)[0], c)
            if q is not None and checker.is_valid(q):
                got.append(q)
                if len(got) == wanted:
                    break
        if len(got) < wanted:
            redrawn += 1
            if redrawn > MAX_CONDITION_REDRAWS:
                raise RuntimeError(
                    f"{scenario.name}: {redrawn} conditions of chunk {chunk} "
                    "gave too few manifold samples"
                )
            continue
        qs += got
        cs += [c] * wanted
    q_arr = np.array(qs, dtype=np.float64).reshape(n_samples, robot.nq)
    c_arr = np.array(cs, dtype=np.float64).reshape(n_samples, scenario.condition_dim)
    return q_arr, c_arr, {"attempts": attempts, "redrawn_conditions": redrawn}


def envelope_min_distance(
    scenario: Scenario, sdf: SignedDistanceField, q: np.ndarray, c: np.ndarray
) -> np.ndarray:
    """d_min of each configuration: min over envelope spheres of (SDF - radius), metres, (B,).

    Args:
        q: (B, nq) radians; c: (B, l).
    """
    import torch

    with torch.no_grad():
        centres, radii = scenario.envelope_torch(torch.as_tensor(q, dtype=torch.float64), c)
    return sdf.envelope_min_distance(centres.numpy(), radii.numpy())


def sample_distance_labels(
    scenario: Scenario,
    sdf: SignedDistanceField,
    rng: np.random.Generator,
    per_class: int = LABELS_PER_CLASS,
    max_attempts: int | None = None,
    batch: int = LABEL_BATCH,
) -> DistanceLabels:
    """Colliding and free on-manifold configurations of one scene with their exact d_min.

    Args:
        scenario: the scenario.
        sdf: the scene's SDF (float64 from ``build_scene``).
        rng: the scene's label generator.
        per_class: labels wanted with d < 0 and with d >= 0.
        max_attempts: projection cap (default ``per_class * MAX_LABEL_ATTEMPTS_PER_LABEL``).
        batch: projections per d_min batch.
    """
    if max_attempts is None:
        max_attempts = per_class * MAX_LABEL_ATTEMPTS_PER_LABEL
    robot, condition_dim = scenario.robot, scenario.condition_dim
    cached = (
        self_collision_checker(scenario, scenario.constraint.default_condition)
        if condition_dim == 0
        else None
    )
    # Dual arm: c differs per sample, and a checker with the tray costs 2 ms to build. The robot
    # alone has a subset of its pairs, so a robot self collision rejects without building one.
    robot_only = CollisionChecker(robot) if cached is None else None
    kept: dict[bool, list[tuple[np.ndarray, np.ndarray, float]]] = {True: [], False: []}
    attempts = converged = self_colliding = 0
    batches_ahead = LABEL_BATCHES_AHEAD
    while attempts < max_attempts and min(len(kept[True]), len(kept[False])) < per_class:
        # Draw the next batches in the order of a one-batch-at-a-time loop and project them in
        # one stacked call; they are consumed batch by batch below, so the labels are the same
        # (to rounding) as projecting each batch alone; what is left over when the scene is full
        # is dropped.
        drawn: list[tuple[np.ndarray, np.ndarray]] = []
        ahead = attempts
        while len(drawn) < batches_ahead and ahead < max_attempts:
            n = min(batch, max_attempts - ahead)
            drawn.append(
                (_random_conditions(scenario, rng, n), robot.random_configurations(rng, n))
            )
            ahead += n
        projected = _project_many(
            scenario,
            np.concatenate([q0 for _, q0 in drawn]),
            np.concatenate([c for c, _ in drawn]),
        )
        start = 0
        for cs, q0s in drawn:
            if min(len(kept[True]), len(kept[False])) >= per_class:
                break
            n = len(q0s)
            found = [(q, c) for q, c in zip(projected[start : start + n], cs) if q is not None]
            start += n
            attempts += n
            if not found:
                continue
            converged += len(found)
            qs = np.array([q for q, _ in found])
            ds = envelope_min_distance(
                scenario,
                sdf,
                qs,
                np.array([c for _, c in found]).reshape(len(found), condition_dim),
            )
            for (q, c), d in zip(found, ds):
                colliding = bool(d < 0.0)
                if len(kept[colliding]) >= per_class:
                    continue
                if cached is not None:
                    valid = cached.is_valid(q)
                else:
                    valid = robot_only.is_valid(q) and self_collision_checker(
                        scenario, c
                    ).is_valid(q)
                if not valid:
                    self_colliding += 1
                    continue
                kept[colliding].append((q, c, float(d)))
        batches_ahead = units_ahead(
            [len(r) for r in kept.values()], per_class, attempts // batch, LABEL_BATCHES_AHEAD
        )
    rows = kept[True] + kept[False]
    return DistanceLabels(
        q=np.array([r[0] for r in rows], dtype=np.float64).reshape(len(rows), robot.nq),
        c=np.array([r[1] for r in rows], dtype=np.float64).reshape(len(rows), condition_dim),
        d=np.array([r[2] for r in rows], dtype=np.float64),
        n_colliding=len(kept[True]),
        n_free=len(kept[False]),
        attempts=attempts,
        converged=converged,
        self_colliding=self_colliding,
    )


# ------------------------------------------------------------------------------ files


def save_npz_atomic(path: Path, arrays: dict) -> None:
    """np.savez_compressed to a temporary name in the same folder, then os.replace."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def scene_file_name(kind: str, index: int) -> str:
    """``train_0007.npz`` / ``test_0042.npz``."""
    return f"{kind}_{index:04d}.npz"


def load_manifold(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """q (N, nq) float64 radians and c (N, l) of a ``manifold.npz``."""
    with np.load(path) as f:
        return f["q"], f["c"]


def load_scene_file(path: str | Path) -> SceneRecord:
    """Decode a scene file written by ``generate``."""
    with np.load(path) as f:
        shape = tuple(int(n) for n in f["occupancy_shape"])
        occupancy = (
            np.unpackbits(f["occupancy_bits"], count=int(np.prod(shape)))
            .astype(bool)
            .reshape(shape)
        )
        test = str(f["kind"]) == "test"
        return SceneRecord(
            scenario=str(f["scenario"]),
            kind=str(f["kind"]),
            index=int(f["index"]),
            seed=int(f["seed"]),
            boxes=tuple(
                Box(center_m=c, size_m=s) for c, s in zip(f["box_centers_m"], f["box_sizes_m"])
            ),
            occupancy=occupancy,
            sdf_m=f["sdf_m"],
            label_q=f["label_q"],
            label_c=f["label_c"],
            label_d=f["label_d"],
            condition=f["condition"] if test else None,
            start=f["start"] if test else None,
            goal=f["goal"] if test else None,
        )


def _existing_mismatch(path: Path, expected: dict) -> str | None:
    """None when the complete file at ``path`` was made with ``expected`` settings, else why
    not."""
    try:
        with np.load(path) as f:
            for key, value in expected.items():
                if key not in f.files:
                    return f"it has no {key!r}"
                if f[key].item() != value:
                    return f"its {key} is {f[key].item()!r}, this run's is {value!r}"
    except (OSError, ValueError, KeyError) as exc:  # unreadable: not ours
        return f"it cannot be read ({exc})"
    return None


def code_version() -> str:
    """``git describe`` of the source tree when it is a checkout, else the package version."""
    root = Path(__file__).resolve().parents[2]
    if (root / "package.xml").exists():
        try:
            out = subprocess.run(
                ["git", "describe", "--always", "--dirty", "--tags"],
                cwd=root,
                capture_output=True,
                text=True,
                timeout=10,
            )
            if out.returncode == 0 and out.stdout.strip():
                return f"git {out.stdout.strip()}"
        except (OSError, subprocess.SubprocessError):
            pass
    try:
        return f"lpo_planner {importlib.metadata.version('lpo_planner')}"
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


# ------------------------------------------------------------------------------ workers

_WORKER: dict = {}


def _init_worker(scenario_name: str) -> None:
    """Worker initializer: one thread per process (the workers are the parallelism), one
    Scenario."""
    import torch

    torch.set_num_threads(1)
    _WORKER["scenario"] = load_scenario(scenario_name)


def _init_pool_worker(scenario_name: str) -> None:
    """Pool initializer: ``_init_worker``, and Ctrl-C ignored: the parent gets it and
    terminates the pool (no traceback per worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init_worker(scenario_name)


def _manifold_job(
    args: tuple[int, int, int, int],
) -> tuple[int, np.ndarray, np.ndarray, dict, float]:
    seed, chunk, n_samples, per_condition = args
    t0 = time.perf_counter()
    q, c, counts = sample_manifold_chunk(
        _WORKER["scenario"], seed, chunk, n_samples, per_condition
    )
    return chunk, q, c, counts, time.perf_counter() - t0


def _scene_job(args: tuple[str, int, int, int, str, int]) -> dict:
    """Draw one scene (and problem) and sample its labels; returns its counts and, under
    ``"file"``, its path and arrays for the driver to write (workers on other machines need
    no shared storage)."""
    from lpo_planner.scenarios.scenes import make_problem

    kind, index, seed, base_seed, path, per_class = args
    scenario: Scenario = _WORKER["scenario"]
    name = scene_file_name(kind, index)[:-4]
    t0 = time.perf_counter()
    requested_seed = seed
    try:
        problem = make_problem(scenario, seed)
    except RuntimeError as exc:
        if kind != "test":
            return {"name": name, "failed": str(exc)}
        # the benchmark problem sets' rule (problems.py): redraw from seed + REPLACEMENT_OFFSET
        seed = requested_seed + REPLACEMENT_OFFSET
        try:
            problem = make_problem(scenario, seed)
        except RuntimeError as exc2:
            return {"name": name, "failed": f"{exc}; replacement: {exc2}"}
    t_problem = time.perf_counter() - t0
    rng = np.random.default_rng([_scenario_index(scenario), int(seed), _LABEL_TAG])
    labels = sample_distance_labels(scenario, problem.scene.sdf, rng, per_class)
    scene = problem.scene
    grid = scenario.grid
    arrays = {
        "format_version": np.int64(FORMAT_VERSION),
        "scenario": np.str_(scenario.name),
        "kind": np.str_(kind),
        "index": np.int64(index),
        "seed": np.int64(seed),
        "requested_seed": np.int64(requested_seed),
        "base_seed": np.int64(base_seed),
        "labels_per_class": np.int64(per_class),
        "box_centers_m": np.array([b.center_m for b in scene.boxes], dtype=np.float64).reshape(
            -1, 3
        ),
        "box_sizes_m": np.array([b.size_m for b in scene.boxes], dtype=np.float64).reshape(-1, 3),
        "occupancy_shape": np.array(scene.occupancy.shape, dtype=np.int64),
        "occupancy_bits": np.packbits(scene.occupancy.reshape(-1)),
        "sdf_m": scene.sdf.values_m.astype(np.float32),
        "grid_origin_m": np.asarray(grid.origin_m, dtype=np.float64),
        "grid_resolution_m": np.float64(grid.resolution_m),
        "label_q": labels.q,
        "label_c": labels.c,
        "label_d": labels.d,
        "label_counts": np.array(
            [
                labels.n_colliding,
                labels.n_free,
                labels.attempts,
                labels.converged,
                labels.self_colliding,
            ],
            dtype=np.int64,
        ),
        "generation_time_s": np.float64(time.perf_counter() - t0),
    }
    if kind == "test":
        arrays |= {
            "condition": np.asarray(problem.condition, dtype=np.float64),
            "start": problem.start,
            "goal": problem.goal,
            "direct_path_collides": np.bool_(problem.direct_path_collides),
        }
    return {
        "name": name,
        "problem_s": t_problem,
        "total_s": time.perf_counter() - t0,
        "file": (path, arrays),
    } | _label_stats(labels)


def _label_stats(labels: DistanceLabels) -> dict:
    return {
        "n_colliding": labels.n_colliding,
        "n_free": labels.n_free,
        "attempts": labels.attempts,
        "converged": labels.converged,
        "self_colliding": labels.self_colliding,
    }


def _stats_from_file(path: Path) -> dict:
    with np.load(path) as f:
        n_col, n_free, attempts, converged, self_col = (int(v) for v in f["label_counts"])
        return {
            "name": path.stem,
            "n_colliding": n_col,
            "n_free": n_free,
            "attempts": attempts,
            "converged": converged,
            "self_colliding": self_col,
            "total_s": float(f["generation_time_s"]),
        }


# ------------------------------------------------------------------------------ driver


def _progress(total: int, desc: str, unit: str, enabled: bool):
    """A tqdm bar (rate and time left) on stderr, or None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, dynamic_ncols=True, smoothing=0.1)


def generate(config: GenerateConfig) -> GenerateResult:
    """Write (or complete) one scenario's data set; see the module docstring.

    Raises:
        ValueError: bad arguments, or an existing file made with other settings (before
            anything is written).
    """
    config.validate()
    t_start = time.perf_counter()
    out = Path(config.out_dir) / config.scenario
    scene_dir = out / "scenes"
    manifold_path = out / "manifold.npz"
    scenario = load_scenario(config.scenario)
    scenario_index, label_iterations = _scenario_index(scenario), scenario.label_max_iterations

    # What exists already, and whether it was made with these settings.
    manifold_expected = {
        "scenario": config.scenario,
        "seed": config.seed,
        "size": config.size,
        "samples_per_condition": SAMPLES_PER_CONDITION,
    }
    manifold_done = manifold_path.exists()
    if manifold_done:
        why = _existing_mismatch(manifold_path, manifold_expected)
        if why:
            raise ValueError(
                f"{manifold_path} exists but {why}: remove it or choose another --out"
            )
    jobs, skipped = [], []
    for kind, count, seed_of in (
        ("train", config.scenes, train_scene_seed),
        ("test", config.test_scenes, test_scene_seed),
    ):
        for i in range(count):
            path = scene_dir / scene_file_name(kind, i)
            seed = seed_of(i, config.seed)
            if path.exists():
                why = _existing_mismatch(
                    path,
                    {
                        "scenario": config.scenario,
                        "requested_seed": seed,
                        "labels_per_class": config.labels_per_class,
                    },
                )
                if why:
                    raise ValueError(f"{path} exists but {why}: remove it or choose another --out")
                skipped.append(path)
            else:
                jobs.append((kind, i, seed, config.seed, str(path), config.labels_per_class))

    scene_dir.mkdir(parents=True, exist_ok=True)
    for stale in list(out.glob(".*.tmp")) + list(scene_dir.glob(".*.tmp")):  # left by a killed run
        stale.unlink(missing_ok=True)

    chunk_size = CONDITIONS_PER_CHUNK * SAMPLES_PER_CONDITION
    manifold_jobs = (
        []
        if manifold_done
        else [
            (config.seed, k, min(chunk_size, config.size - k * chunk_size), SAMPLES_PER_CONDITION)
            for k in range(-(-config.size // chunk_size))
        ]
    )
    timings = {"manifold": 0.0, "scenes": 0.0}
    manifold_counts = {"attempts": 0, "redrawn_conditions": 0}
    scene_stats: list[dict] = []
    failed: list[str] = []
    if manifold_jobs or jobs:
        workers = min(config.workers, max(len(manifold_jobs), len(jobs)))
        if config.ray:
            executor = RayExecutor(config.ray_address, workers, _init_worker, (config.scenario,))
        else:
            executor = ProcessExecutor(workers, _init_pool_worker, (config.scenario,))
        with executor as pool:
            if manifold_jobs:
                t0 = time.perf_counter()
                bar = _progress(config.size, f"{config.scenario} manifold", "q", config.progress)
                parts = {}
                for k, q, c, counts, _ in pool.imap_unordered(_manifold_job, manifold_jobs):
                    parts[k] = (q, c)
                    for key in manifold_counts:
                        manifold_counts[key] += counts[key]
                    if bar is not None:
                        bar.update(len(q))
                        accepted = sum(len(p[0]) for p in parts.values())
                        bar.set_postfix(accept=f"{accepted / manifold_counts['attempts']:.2f}")
                if bar is not None:
                    bar.close()
                q = np.concatenate([parts[k][0] for k in sorted(parts)])
                c = np.concatenate([parts[k][1] for k in sorted(parts)])
                save_npz_atomic(
                    manifold_path,
                    {
                        "format_version": np.int64(FORMAT_VERSION),
                        "q": q,
                        "c": c,
                        "scenario": np.str_(config.scenario),
                        "seed": np.int64(config.seed),
                        "size": np.int64(config.size),
                        "samples_per_condition": np.int64(SAMPLES_PER_CONDITION),
                        "tolerance": np.float64(TOLERANCE),
                        "max_iterations": np.int64(label_iterations),
                        "attempts": np.int64(manifold_counts["attempts"]),
                        "redrawn_conditions": np.int64(manifold_counts["redrawn_conditions"]),
                    },
                )
                timings["manifold"] = time.perf_counter() - t0
            if jobs:
                t0 = time.perf_counter()
                bar = _progress(len(jobs), f"{config.scenario} scenes", "scene", config.progress)
                for stats in pool.imap_unordered(_scene_job, jobs):
                    if "file" in stats:
                        path, arrays = stats.pop("file")
                        save_npz_atomic(Path(path), arrays)
                    if "failed" in stats:
                        failed.append(f"{stats['name']}: {stats['failed']}")
                    else:
                        scene_stats.append(stats)
                    if bar is not None:
                        bar.update(1)
                        if scene_stats:
                            labels = sum(s["n_colliding"] + s["n_free"] for s in scene_stats)
                            projections = sum(s["attempts"] for s in scene_stats)
                            bar.set_postfix(proj_per_label=f"{projections / max(1, labels):.1f}")
                if bar is not None:
                    bar.close()
                timings["scenes"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start

    all_stats = sorted(
        scene_stats + [_stats_from_file(p) for p in skipped], key=lambda s: s["name"]
    )
    short = [
        s["name"]
        for s in all_stats
        if s["n_colliding"] < config.labels_per_class or s["n_free"] < config.labels_per_class
    ]
    with np.load(manifold_path) as f:
        manifold_info = {
            "size": int(f["size"]),
            "attempts": int(f["attempts"]),
            "redrawn_conditions": int(f["redrawn_conditions"]),
        }
    metadata = {
        "scenario": config.scenario,
        "scenario_index": scenario_index,
        "format_version": FORMAT_VERSION,
        "seed": config.seed,
        "size": config.size,
        "scenes": config.scenes,
        "test_scenes": config.test_scenes,
        "labels_per_class": config.labels_per_class,
        "workers": config.workers,
        "code_version": code_version(),
        "machine": (
            f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
        ),
        "tolerance": TOLERANCE,
        "max_iterations": label_iterations,
        "samples_per_condition": SAMPLES_PER_CONDITION,
        "scene_seeds": {
            "train": [
                train_scene_seed(0, config.seed),
                train_scene_seed(config.scenes - 1, config.seed),
            ],
            "test": [
                test_scene_seed(0, config.seed),
                test_scene_seed(config.test_scenes - 1, config.seed),
            ],
        },
        "this_run": {
            "timings_s": timings,
            "manifold_written": bool(manifold_jobs),
            "scenes_written": len(scene_stats),
            "scenes_skipped": len(skipped),
        },
        "manifold": manifold_info,
        "labels": {
            "scenes": len(all_stats),
            "colliding": sum(s["n_colliding"] for s in all_stats),
            "free": sum(s["n_free"] for s in all_stats),
            "projections": sum(s["attempts"] for s in all_stats),
            "converged": sum(s["converged"] for s in all_stats),
            "self_colliding": sum(s["self_colliding"] for s in all_stats),
            "mean_scene_time_s": float(np.mean([s["total_s"] for s in all_stats]))
            if all_stats
            else 0.0,
            "short_scenes": {
                s["name"]: [s["n_colliding"], s["n_free"]] for s in all_stats if s["name"] in short
            },
        },
        "failed_scenes": failed,
    }
    _write_text_atomic(out / "metadata.json", json.dumps(metadata, indent=2) + "\n")
    return GenerateResult(
        out, bool(manifold_jobs), len(scene_stats), len(skipped), failed, short, timings, metadata
    )
