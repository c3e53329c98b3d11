"""The planners' shared interface: construction, input checks, time limit, verification,
shortcutting and time parameterisation around a subclass's search.

A planner is built once per scene, ``Planner(scenario, boxes, options)``, and plans any number of
queries in it with ``plan(start, goal, condition, time_limit_s, seed)``. ``plan`` runs:

1. input checks: shapes, NaN and the condition's range raise ValueError (a caller's bug); a
   start or goal outside the joint limits, off the manifold (||h|| > ``verify_tolerance``) or in
   collision is a planning outcome (START_INVALID / GOAL_INVALID, the message says which).
   Endpoints are never projected: the start is where the robot is and the goal is what the
   caller asked for, so moving either would return a path that does not connect them;
2. seeding: the search draws all its randomness from its own ``np.random.Generator``
   (``SearchContext.rng``, ``np.random.default_rng(seed)``), so the same call gives the same
   path; numpy's and torch's global generators are neither seeded nor drawn from;
3. ``prepare(condition)``: per-condition setup of a planner (outside the time limit, reported
   as ``setup_time_s``);
4. ``_search(context)``: the subclass's tree search until a path or the deadline
   (``time_limit_s`` after the call); it polls ``context.expired()`` at least once per edge, so
   a timed-out call returns within about one edge check (milliseconds) of the limit;
5. check: densify the path on the manifold and verify it (``verify.py``); a path failing
   verification is never returned as solved (INVALID_PATH, with the reason);
6. shortcut (``shortcut.py``: a fixed number of attempts, cut short by the deadline and by
   ``shortcut_time_s``), densify and verify again (falling back to the unshortened verified
   path should that fail), then time-parameterise within the robot's limits (``timing.py``).

Planners register by name (``register_planner``) and are built by ``make_planner``.
"""

from __future__ import annotations

import abc
import dataclasses
import inspect
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from lpo_planner.kinematics.constraints import project
from lpo_planner.planning.geodesic import GEODESIC_MAX_STEP_RATIO, GEODESIC_STEP_RAD
from lpo_planner.planning.profile import TimedChecker, timed_projection
from lpo_planner.planning.result import (
    PlanResult,
    PlanStatus,
    SearchCounts,
    SearchProfile,
    path_length_rad,
)
from lpo_planner.planning.shortcut import shortcut_path
from lpo_planner.planning.smoothing import smooth
from lpo_planner.planning.timing import distinct_waypoints, time_parameterize
from lpo_planner.planning.verify import (
    PROJECTION_TOLERANCE,
    VERIFY_TOLERANCE,
    Projection,
    densify,
    verify_path,
)
from lpo_planner.scenarios.definitions import Scenario
from lpo_planner.world.collision import CollisionChecker, MapGeometry
from lpo_planner.world.geometry import Box, GridSpec

DEFAULT_TIME_LIMIT_S = 60.0
"""Default time limit of ``plan``, seconds (the paper's benchmark used 300 s)."""
VERIFY_RESERVE_FRACTION = 0.2
"""With ``answer_within_limit``, the share of the limit the search leaves for verifying its
path (densification and exact checks cost a few ms per waypoint)."""
MIN_VERIFY_RESERVE_S = 0.2
"""The verification reserve is at least this (a 15 rad dual-arm path densifies to about 300
waypoints, each projected and checked), but never more than half the limit, seconds."""
POST_MARGIN_S = 0.01
"""With a deadline, the time kept after shortcutting for the time parameterisation, seconds."""


@dataclass
class PlannerOptions:
    """Settings every planner shares (a planner's own options class adds its search settings).

    Attributes:
        projection_tolerance: ||h|| at which a projection (paper eq. 1) has converged. 1e-4 as
            the reference; looser is faster per projection and less exact.
        projection_max_iterations: Newton steps per projection. Steps start near the manifold
            (about 3 iterations); 50 leaves room for the 0.5 rad extension steps.
        delta_rad: discrete geodesic step for edge checks and densification (reference 0.05
            rad): finer is safer and slower.
        lam: the geodesic fails where one projected step exceeds lam x delta (reference 5).
        verify_tolerance: ||h|| bound of the final verification and of the start and goal
            (``verify.VERIFY_TOLERANCE``, 10 x the projection tolerance).
        shortcut_attempts: random shortcut attempts (0 disables shortcutting). Each costs up
            to one geodesic walk between two waypoints (milliseconds to a few hundred ms).
        shortcut_time_s: cap on shortcutting, seconds (also cut by the plan's deadline).
            Determinism holds while neither cap is hit.
        velocity_scaling, acceleration_scaling: factors in (0, 1] on the joint limits used by
            the time parameterisation.
        time_parameterize: build ``PlanResult.trajectory`` (False: leave it None).
        jerk_limited: smooth that trajectory into one with continuous acceleration and bounded
            jerk (``smoothing.smooth``, the robot's jerk limits), checked again at its samples.
    """

    projection_tolerance: float = PROJECTION_TOLERANCE
    projection_max_iterations: int = 50
    delta_rad: float = GEODESIC_STEP_RAD
    lam: float = GEODESIC_MAX_STEP_RATIO
    verify_tolerance: float = VERIFY_TOLERANCE
    shortcut_attempts: int = 50
    shortcut_time_s: float = 2.0
    velocity_scaling: float = 1.0
    acceleration_scaling: float = 1.0
    time_parameterize: bool = True
    jerk_limited: bool = True

    def __post_init__(self) -> None:
        positive = (
            "projection_tolerance",
            "delta_rad",
            "verify_tolerance",
            "velocity_scaling",
            "acceleration_scaling",
        )
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name in ("velocity_scaling", "acceleration_scaling"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)!r}")
        if not (np.isfinite(self.lam) and self.lam >= 1.0):
            raise ValueError(f"lam must be a number >= 1, got {self.lam!r}")
        if int(self.projection_max_iterations) < 1 or int(self.shortcut_attempts) < 0:
            raise ValueError("projection_max_iterations must be >= 1 and shortcut_attempts >= 0")
        if not (self.shortcut_time_s >= 0.0):
            raise ValueError(f"shortcut_time_s must be >= 0, got {self.shortcut_time_s!r}")


@dataclass
class SearchStats(SearchCounts):
    """Counters a search fills in (copied into ``PlanResult``), besides its time split and
    counts (``SearchCounts``).

    Attributes:
        iterations: main-loop iterations.
        replans: candidate paths rejected by a lazy check.
        moved_waypoints, moves_succeeded: local path optimisation counts (LPO).
        check_time_s: time the search spent in lazy path checks (reported as check time,
            not search time: the paper's Fig. 6 split).
        tree_sizes: nodes per tree (start tree, goal tree).
        fallback: the latent search gave way to its configuration-space fallback (LCBiRRT's
            ``fallback_replans``).
    """

    iterations: int = 0
    replans: int = 0
    moved_waypoints: int = 0
    moves_succeeded: int = 0
    check_time_s: float = 0.0
    tree_sizes: tuple[int, ...] = ()
    fallback: bool = False


@dataclass
class SearchContext:
    """Everything a search needs for one query.

    Attributes:
        start, goal: shape (nq,), radians, valid.
        condition: c, shape (l,).
        checker: Coal checker of this scene and condition.
        project: ``project(q) -> (q_projected, converged)`` with the planner's settings.
        rng: the query's random generator (seeded).
        deadline_s: ``time.perf_counter()`` value at which the search must stop.
        stats: counters the search updates.
        cancelled: set by another thread to stop the search (``Planner.cancel``).
    """

    start: np.ndarray
    goal: np.ndarray
    condition: np.ndarray
    checker: CollisionChecker
    project: Projection
    rng: np.random.Generator
    deadline_s: float
    stats: SearchStats = field(default_factory=SearchStats)
    cancelled: threading.Event = field(default_factory=threading.Event)

    def expired(self) -> bool:
        """Whether the time limit has passed or the plan was cancelled (``Planner.cancel``)."""
        return time.perf_counter() >= self.deadline_s or self.cancelled.is_set()


@dataclass(frozen=True)
class SearchOutcome:
    """What ``Planner._search`` returns.

    Attributes:
        path: waypoints from start to goal, shape (k, nq), radians, or None when none was found.
        message: why not (or how it was found).
    """

    path: np.ndarray | None
    message: str


class Planner(abc.ABC):
    """Base class: a planner for one scene of one scenario.

    Args:
        scenario: robot, constraint and fixed objects.
        boxes: the scene's obstacle boxes beside the scenario's fixed ones (world frame).
        options: the planner's options (default: ``options_type()``).

    Subclasses set ``name`` and ``options_type`` and implement ``_search``; they may override
    ``prepare``. Not thread-safe (the constraint and checker use scratch data).
    """

    name: ClassVar[str] = "base"
    options_type: ClassVar[type[PlannerOptions]] = PlannerOptions

    def __init__(
        self, scenario: Scenario, boxes: Sequence[Box] = (), options: PlannerOptions | None = None
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(
                "scenario must be a lpo_planner.scenarios.definitions.Scenario, "
                f"got {type(scenario).__name__}"
            )
        self.scenario = scenario
        self.robot = scenario.robot
        self.constraint = scenario.constraint
        self.boxes = tuple(boxes)
        for k, box in enumerate(self.boxes):
            if not isinstance(box, Box):
                raise ValueError(
                    f"boxes[{k}] is a {type(box).__name__}, not a lpo_planner.world.geometry.Box"
                )
        self.options = self.options_type() if options is None else options
        if not isinstance(self.options, self.options_type):
            raise ValueError(
                f"{type(self).__name__} takes {self.options_type.__name__}, "
                f"got {type(options).__name__}"
            )
        self.acceleration_limits_rad_s2 = np.asarray(
            self.robot.acceleration_limit_rad_s2, dtype=float
        )
        """The robot's joint acceleration limits, rad/s^2, shape (nq,) (``RobotModel``)."""
        self._checker_key: bytes | None = None
        self._checker: CollisionChecker | None = None
        self.collision_map: MapGeometry | None = None
        self.include_fixed_objects = True
        self._cancelled = threading.Event()
        self.phase = "idle"
        """What the running ``plan`` does: "setup", "search", "post-processing" (or "idle")."""
        self.live_stats = SearchStats()
        """The running (or last) search's counters, updated as it goes."""
        self.setup_note = ""
        """Set by ``prepare`` when the setup did not finish (e.g. a graph still being built)."""

    def cancel(self) -> None:
        """Stop the running ``plan`` (from another thread) at its next deadline poll: it returns
        CANCELLED within about one edge check. Cleared when the next ``plan`` starts."""
        self._cancelled.set()

    def set_collision_map(
        self,
        occupancy: np.ndarray | MapGeometry | None,
        grid: GridSpec | None = None,
        include_fixed_objects: bool = True,
    ) -> None:
        """Check collisions exactly against an occupancy grid too (e.g. a sensor map).

        Args:
            occupancy: bool, shape ``grid.shape``, indexed ``[x, y, z]``; or the map already
                built into obstacles (``collision.MapGeometry``, shared, never rebuilt here);
                None: no map.
            grid: its layout, world frame (default: the scenario's model grid); any resolution.
            include_fixed_objects: also check the scenario's fixed objects (shelf or tables)
                as exact boxes.
        """
        if isinstance(occupancy, MapGeometry):
            self.collision_map = occupancy
        else:
            grid = grid or self.scenario.grid
            if occupancy is not None and tuple(np.shape(occupancy)) != grid.shape:
                raise ValueError(
                    f"collision map of shape {np.shape(occupancy)} does not match "
                    f"its grid {grid.shape}"
                )
            # built once here: every condition's checker shares it
            self.collision_map = (
                None if occupancy is None else MapGeometry.from_occupancy(occupancy, grid)
            )
        self.include_fixed_objects = bool(include_fixed_objects)
        self._checker, self._checker_key = None, None

    # --------------------------------------------------------------------------- helpers
    def checker_for(self, condition: np.ndarray) -> CollisionChecker:
        """The Coal checker of this scene for condition c (cached for the last c)."""
        key = np.asarray(condition, dtype=float).tobytes()
        if self._checker is None or key != self._checker_key:
            self._checker = self.scenario.collision_checker(
                condition,
                self.boxes,
                include_fixed=self.include_fixed_objects,
                map_geometry=self.collision_map,
            )
            self._checker_key = key
        return self._checker

    def projection_for(self, condition: np.ndarray) -> Projection:
        """``project(q) -> (q, converged)`` onto the manifold of c with this planner's settings."""
        constraint, tol, iters = (
            self.constraint,
            self.options.projection_tolerance,
            self.options.projection_max_iterations,
        )

        def project_fn(q: np.ndarray) -> tuple[np.ndarray, bool]:
            r = project(
                constraint, q, condition, tolerance=tol, max_iterations=iters, validate=False
            )
            return r.q, r.converged

        return project_fn

    def endpoint_problem(
        self,
        q: np.ndarray,
        condition: np.ndarray,
        what: str = "configuration",
        checker: CollisionChecker | None = None,
    ) -> tuple[str, str] | None:
        """Why ``q`` cannot be a path's end, or None.

        Returns:
            ``(kind, message)``: kind is ``"limits"`` (outside the joint limits),
            ``"constraint"`` (||h|| above ``verify_tolerance``) or ``"collision"``; the message
            names the joint, the residual or the colliding pairs.
        """
        checker = checker or self.checker_for(condition)
        lo, hi = self.robot.lower_rad, self.robot.upper_rad
        if not self.robot.within_limits(q):
            j = int(np.argmax((q < lo - 1e-9) | (q > hi + 1e-9)))
            return "limits", (
                f"{what} is outside the joint limits "
                f"({self.robot.joint_names[j]} = {q[j]:.6g} rad, "
                f"limits [{lo[j]:.4f}, {hi[j]:.4f}])"
            )
        residual = float(np.linalg.norm(self.constraint.value(q, condition)))
        if not residual <= self.options.verify_tolerance:
            return "constraint", (
                f"{what} violates the constraint (||h|| = {residual:.2e} > "
                f"{self.options.verify_tolerance:.0e}; endpoints are not projected)"
            )
        if not checker.is_valid(q):
            pairs = checker.colliding_pairs(q)
            shown = ", ".join(f"{a} / {b}" for a, b in pairs[:3]) + (
                " ..." if len(pairs) > 3 else ""
            )
            return "collision", f"{what} is in collision ({shown})"
        return None

    # ------------------------------------------------------------------------ subclass API
    def prepare(self, condition: np.ndarray, deadline_s: float | None = None) -> None:
        """Per-condition setup before a search (default: nothing). ``plan`` calls it outside the
        time limit, or inside it with ``answer_within_limit`` (then it stops at ``deadline_s``,
        a ``time.perf_counter()`` value, and says so in ``setup_note``); callers may call it
        ahead of time."""

    @abc.abstractmethod
    def _search(self, context: SearchContext) -> SearchOutcome:
        """Find a path from ``context.start`` to ``context.goal`` before ``context.deadline_s``."""

    # ------------------------------------------------------------------------------ plan
    def _sample_problem(
        self, samples: np.ndarray, condition: np.ndarray, checker: CollisionChecker
    ) -> int | None:
        """The index of the first sampled configuration (m, nq) off the manifold (||h|| above
        ``verify_tolerance``), outside the joint limits or in collision; None when all pass."""
        tol = self.options.verify_tolerance
        for k, q in enumerate(samples):
            if self.constraint.residual(q, condition) > tol or not checker.is_valid(q):
                return k
        return None

    def plan(
        self,
        start: np.ndarray,
        goal: np.ndarray,
        condition: np.ndarray | None = None,
        time_limit_s: float = DEFAULT_TIME_LIMIT_S,
        seed: int | None = 0,
        answer_within_limit: bool = False,
        cancelled: threading.Event | None = None,
    ) -> PlanResult:
        """Plan from ``start`` to ``goal`` on the manifold of ``condition`` (see the module
        docstring). ``cancelled``: an event that stops this plan when set (the caller's own,
        which ``plan`` never clears, so a cancellation cannot be lost in a race); None: the
        planner's, which ``cancel`` sets and each ``plan`` clears. ``phase`` and
        ``live_stats`` show the progress from another thread.

        Args:
            start, goal: shape (nq,), radians.
            condition: c, shape (l,); None for a scenario without a condition.
            time_limit_s: wall-clock limit, seconds (positive): of the search (the benchmark
                protocol: setup, verification, shortcutting and timing come on top), or with
                ``answer_within_limit`` of the whole call (MoveIt's ``allowed_planning_time``):
                setup counts, the search stops early by ``VERIFY_RESERVE_FRACTION`` of the limit
                (at least ``MIN_VERIFY_RESERVE_S``, at most half of it) so the exact verification
                completes, and shortcutting gets what is left.
            seed: seed of every random generator (None: fresh entropy, not reproducible).
            answer_within_limit: see ``time_limit_s``.

        Returns:
            A ``PlanResult``. Raises ValueError on malformed input.
        """
        t0 = time.perf_counter()
        start = self.robot.check_configuration(start, "start")
        goal = self.robot.check_configuration(goal, "goal")
        condition = self.constraint.check_condition(condition)
        if not (
            isinstance(time_limit_s, (int, float))
            and np.isfinite(time_limit_s)
            and time_limit_s > 0
        ):
            raise ValueError(
                f"time_limit_s must be a positive number of seconds, got {time_limit_s!r}"
            )
        if seed is not None and not (
            isinstance(seed, (int, np.integer)) and 0 <= int(seed) < 2**32
        ):
            raise ValueError(f"seed must be an integer in [0, 2^32) or None, got {seed!r}")
        if cancelled is None:
            self._cancelled.clear()
            cancelled = self._cancelled
        self.setup_note = ""
        limit_end = t0 + float(time_limit_s)
        reserve_s = min(
            max(VERIFY_RESERVE_FRACTION * float(time_limit_s), MIN_VERIFY_RESERVE_S),
            0.5 * float(time_limit_s),
        )
        deadline = limit_end - (reserve_s if answer_within_limit else 0.0)
        checker = self.checker_for(condition)

        def finish(status: PlanStatus, message: str, **fields) -> PlanResult:
            fields.setdefault("path", np.empty((0, self.robot.nq)))
            return PlanResult(
                status,
                message,
                self.name,
                seed=seed,
                planning_time_s=time.perf_counter() - t0 - fields.get("setup_time_s", 0.0),
                **fields,
            )

        for q, what, status in (
            (start, "start", PlanStatus.START_INVALID),
            (goal, "goal", PlanStatus.GOAL_INVALID),
        ):
            problem = self.endpoint_problem(q, condition, what, checker)
            if problem is not None:
                return finish(status, problem[1], endpoint_issue=problem[0])

        rng = np.random.default_rng(
            seed
        )  # the query's only source of randomness (module docstring, step 2)
        t_setup = time.perf_counter()
        self.phase = "setup"
        self.prepare(condition, deadline if answer_within_limit else None)
        setup_s = time.perf_counter() - t_setup
        if not answer_within_limit:
            deadline += setup_s
            limit_end += setup_s
        project_fn = self.projection_for(condition)
        stats = SearchStats()
        ctx = SearchContext(
            start,
            goal,
            condition,
            TimedChecker(checker, stats),
            timed_projection(project_fn, stats),
            rng,
            deadline,
            stats,
            cancelled=cancelled,
        )

        t_search = time.perf_counter()
        self.phase, self.live_stats = "search", ctx.stats
        try:
            outcome = self._search(ctx)
        finally:
            self.phase = "post-processing"
        search_s = time.perf_counter() - t_search - ctx.stats.check_time_s
        st = ctx.stats
        common = dict(
            setup_time_s=setup_s,
            search_time_s=search_s,
            iterations=st.iterations,
            replans=st.replans,
            moved_waypoints=st.moved_waypoints,
            moves_succeeded=st.moves_succeeded,
            tree_sizes=tuple(st.tree_sizes),
            fallback=st.fallback,
            profile=SearchProfile.of(st),
        )
        if cancelled.is_set():
            return finish(
                PlanStatus.CANCELLED,
                "cancelled before a path was verified",
                check_time_s=st.check_time_s,
                **common,
            )
        if outcome.path is None:
            status = PlanStatus.TIMED_OUT if ctx.expired() else PlanStatus.FAILED
            message = (
                f"no path within {time_limit_s:.3g} s"
                if status is PlanStatus.TIMED_OUT
                else outcome.message
            )
            if st.fallback and status is PlanStatus.TIMED_OUT:
                message += f" (configuration-space fallback after {st.replans} replans)"
            if self.setup_note:
                message += f" ({self.setup_note})"
            return finish(status, message, check_time_s=st.check_time_s, **common)

        opts = self.options
        t_check = time.perf_counter()
        raw = np.asarray(outcome.path, dtype=float)
        raw_length = path_length_rad(raw)
        verified = self._densify_and_verify(raw, start, goal, condition, checker, project_fn)
        verify_s = time.perf_counter() - t_check
        check_s = st.check_time_s + verify_s
        if isinstance(verified, str):
            return finish(
                PlanStatus.INVALID_PATH,
                f"the search's path failed verification: {verified}",
                check_time_s=check_s,
                raw_path_length_rad=raw_length,
                **common,
            )

        t_post = time.perf_counter()
        path, note, attempts, accepted = verified, "", 0, 0
        # shortcutting ends in time for a second verification (no longer than the first: the
        # shortened path is shorter), the time parameterisation and the jerk limiting (which
        # checks about as many configurations again)
        rechecks = 2 if opts.jerk_limited else 1
        reserve = rechecks * verify_s + POST_MARGIN_S if answer_within_limit else 0.0
        shortcut_end = min(limit_end - reserve, t_post + opts.shortcut_time_s)
        if opts.shortcut_attempts > 0 and shortcut_end > t_post and not cancelled.is_set():
            short = shortcut_path(
                checker,
                project_fn,
                verified,
                rng,
                opts.shortcut_attempts,
                shortcut_end,
                opts.delta_rad,
                opts.lam,
                cancelled=cancelled,
            )
            attempts = short.attempts
            if short.accepted:
                t_recheck = time.perf_counter()
                again = self._densify_and_verify(
                    short.path, start, goal, condition, checker, project_fn
                )
                recheck_s = time.perf_counter() - t_recheck
                check_s += recheck_s
                t_post += recheck_s
                if isinstance(again, str):
                    note = (
                        f"; shortcut path failed verification ({again}), kept the unshortened path"
                    )
                else:
                    path, accepted = again, short.accepted
            if short.stopped_by_deadline:
                note += (
                    f"; shortcutting stopped after {attempts} of {opts.shortcut_attempts} "
                    "attempts (time)"
                )
        # repeated waypoints (start == goal gives two) are one point of the trajectory
        path = distinct_waypoints(path)
        trajectory = None
        if opts.time_parameterize:
            trajectory = time_parameterize(
                path,
                self.robot.velocity_limit_rad_s,
                self.acceleration_limits_rad_s2,
                opts.velocity_scaling,
                opts.acceleration_scaling,
                tuple(self.robot.joint_names),
            )
            limits = trajectory.check_limits()
            if not limits:
                return finish(
                    PlanStatus.INVALID_PATH,
                    f"time parameterisation broke the limits: {limits.reason}",
                    check_time_s=check_s,
                    raw_path_length_rad=raw_length,
                    **common,
                )
            if opts.jerk_limited:
                smoothed = smooth(
                    trajectory,
                    self.robot.jerk_limit_rad_s3,
                    lambda samples: self._sample_problem(samples, condition, checker),
                    self.robot.lower_rad,
                    self.robot.upper_rad,
                    opts.delta_rad,
                    limit_end - POST_MARGIN_S if answer_within_limit else float("inf"),
                )
                if smoothed.trajectory is not None:
                    trajectory = smoothed.trajectory
                note += f"; {smoothed.message}"
        post_s = time.perf_counter() - t_post
        length = path_length_rad(path)
        message = (
            f"{outcome.message}; verified {len(path)} waypoint{'s' if len(path) != 1 else ''}, "
            f"{length:.2f} rad "
            f"({accepted} of {attempts} shortcuts)" + note
        )
        return finish(
            PlanStatus.SOLVED,
            message,
            path=path,
            check_time_s=check_s,
            shortcut_time_s=post_s,
            path_length_rad=length,
            raw_path_length_rad=raw_length,
            shortcuts=accepted,
            shortcut_attempts=attempts,
            trajectory=trajectory,
            **common,
        )

    def _densify_and_verify(
        self, path, start, goal, condition, checker, project_fn
    ) -> np.ndarray | str:
        """The densified path if it verifies, else the reason it does not."""
        opts = self.options
        dense = densify(project_fn, path, opts.delta_rad, opts.lam)
        if not dense:
            return dense.reason
        result = verify_path(
            self.scenario,
            checker,
            dense.path,
            start,
            goal,
            condition,
            opts.verify_tolerance,
            delta_rad=opts.delta_rad,
        )
        return dense.path if result else result.reason


PLANNERS: dict[str, type[Planner]] = {}
"""Planner classes by registry name (filled by ``register_planner``)."""


def register_planner(cls: type[Planner]) -> type[Planner]:
    """Class decorator: add a planner to ``PLANNERS`` under ``cls.name``."""
    if cls.name in PLANNERS and PLANNERS[cls.name] is not cls:
        raise ValueError(
            f"a planner named {cls.name!r} is already registered ({PLANNERS[cls.name].__name__})"
        )
    PLANNERS[cls.name] = cls
    return cls


def make_planner(
    name: str,
    scenario: Scenario,
    boxes: Sequence[Box] = (),
    options: PlannerOptions | None = None,
    **kwargs,
) -> Planner:
    """Build a registered planner by name.

    Keyword arguments naming a field of the planner's options class set that option (on
    ``options`` if given, else on the defaults); the others go to the planner's constructor
    (e.g. the learned planners' models). Raises ValueError for an unknown name or keyword.
    """
    cls = PLANNERS.get(name)
    if cls is None:
        raise ValueError(f"unknown planner {name!r}; known: {', '.join(sorted(PLANNERS))}")
    names = {f.name for f in dataclasses.fields(cls.options_type)}
    option_kwargs = {k: v for k, v in kwargs.items() if k in names}
    other = {k: v for k, v in kwargs.items() if k not in names}
    accepted = set(inspect.signature(cls.__init__).parameters) - {
        "self",
        "scenario",
        "boxes",
        "options",
    }
    unknown = sorted(set(other) - accepted)
    if unknown:
        raise ValueError(
            f"planner {name!r} has no option or argument {', '.join(unknown)} "
            f"(options: {', '.join(sorted(names))}; "
            f"arguments: {', '.join(sorted(accepted)) or 'none'})"
        )
    base = cls.options_type() if options is None else options
    opts = dataclasses.replace(base, **option_kwargs) if option_kwargs else base
    return cls(scenario, boxes, opts, **other)
