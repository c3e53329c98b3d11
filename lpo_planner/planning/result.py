"""What a planning call returns: ``PlanStatus`` and the ``PlanResult`` dataclass.

A result always says what happened (status and a message), how long each phase took (the
paper's Fig. 6 splits planning time into path search and path check) and what the planner did
(tree sizes, replans, moved waypoints). Failure is never a bare None: ``path`` is empty and the
message gives the reason.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, fields

import numpy as np

from lpo_planner.planning.timing import TimedTrajectory


class PlanStatus(enum.Enum):
    """Outcome of ``Planner.plan``."""

    SOLVED = "solved"
    """A path was found, verified, shortened, verified again and time-parameterised."""
    TIMED_OUT = "timed_out"
    """The search found no path within the time limit."""
    START_INVALID = "start_invalid"
    """The start violates the constraint, leaves the joint limits or is in collision."""
    GOAL_INVALID = "goal_invalid"
    """The goal violates the constraint, leaves the joint limits or is in collision."""
    INVALID_PATH = "invalid_path"
    """The search returned a path that failed the final exact verification (or its timing
    broke the limits): never handed out, the message says why."""
    FAILED = "failed"
    """The search gave up before the time limit (e.g. an iteration limit)."""
    CANCELLED = "cancelled"
    """``Planner.cancel`` stopped the plan (e.g. the node is shutting down)."""


@dataclass
class SearchCounts:
    """The time split and counts a search accumulates (``planning.profile``'s timed checker,
    projection and networks fill them in): seconds and counts over the search and its lazy path
    checks, post-processing excluded. ``SearchStats`` counts into them during a search,
    ``SearchProfile`` reports them.

    Attributes:
        collision_time_s, collision_checks: exact Coal checks (configurations).
        projection_time_s, projections: Newton projections onto the manifold.
        network_time_s, network_queries: network batches (latent planners only).
        latent_edges, q_edges: edges of the found path whose node came from a latent step
            (ConstrainedExtendZ, decoded) or from a configuration-space step
            (ConstrainedExtendQ, LatentJump, a CBiRRT2 tree); 0 / 0 without a path.
    """

    collision_time_s: float = 0.0
    collision_checks: int = 0
    projection_time_s: float = 0.0
    projections: int = 0
    network_time_s: float = 0.0
    network_queries: int = 0
    latent_edges: int = 0
    q_edges: int = 0


@dataclass
class SearchProfile(SearchCounts):
    """Where the search's time went and what it did (``SearchCounts``), with
    ``lazy_check_time_s``: of the search, the time in lazy path checks (the rest of
    ``PlanResult.check_time_s`` is the final verification)."""

    lazy_check_time_s: float = 0.0

    @classmethod
    def of(cls, stats) -> SearchProfile:
        """The profile of a ``SearchStats``."""
        names = [f.name for f in fields(SearchCounts)]
        return cls(**{n: getattr(stats, n) for n in names}, lazy_check_time_s=stats.check_time_s)


@dataclass
class PlanResult:
    """Outcome of one planning call.

    Attributes:
        status: what happened.
        message: a human-readable account (the reason on failure).
        planner: the planner's registry name.
        path: the verified, shortened, densified path, shape (k, nq), radians; shape (0, nq)
            unless ``status`` is SOLVED. Consecutive waypoints are at most the verification
            step apart (``PlannerOptions.verify_delta_rad`` plus its slack).
        planning_time_s: wall time of ``plan`` from its call to its return, setup excluded.
        search_time_s: time spent growing trees (for CBiRRT2 this includes the edge checks
            done while extending, as in Berenson et al.; for the latent planners it excludes the
            lazy path checks, which count in ``check_time_s``).
        check_time_s: time spent validating candidate paths (lazy checks during the search plus
            the final densify + verification passes).
        shortcut_time_s: time spent shortcutting and time-parameterising.
        setup_time_s: one-off preparation for this condition (e.g. the precomputed graph's
            configuration set), outside the time limit and outside ``planning_time_s``.
        iterations: main-loop iterations of the search.
        replans: candidate paths rejected by a lazy check (0 for CBiRRT2, which checks eagerly).
        moved_waypoints: waypoints the local path optimisation tried to move (LPO only).
        moves_succeeded: of those, moves that reached a valid configuration.
        tree_sizes: nodes per tree, (start tree, goal tree).
        fallback: LCBiRRT(-LPO) only: after ``fallback_replans`` rejected candidate paths
            the search went on as CBiRRT2 (the path, if any, is CBiRRT2's).
        path_length_rad: joint-space length of ``path`` (sum of Euclidean steps), radians.
        raw_path_length_rad: length of the path the search returned, before shortcutting.
        shortcuts: shortcuts accepted (of ``shortcut_attempts`` tried).
        shortcut_attempts: shortcut attempts made.
        trajectory: ``path`` timed within the velocity and acceleration limits, or None.
        seed: the seed the call ran with.
        endpoint_issue: for START_INVALID / GOAL_INVALID, what is wrong: ``"limits"``,
            ``"constraint"`` or ``"collision"``; empty otherwise.
        profile: the search's time split and counts (``SearchProfile``).
    """

    status: PlanStatus
    message: str
    planner: str
    path: np.ndarray
    planning_time_s: float = 0.0
    search_time_s: float = 0.0
    check_time_s: float = 0.0
    shortcut_time_s: float = 0.0
    setup_time_s: float = 0.0
    iterations: int = 0
    replans: int = 0
    moved_waypoints: int = 0
    moves_succeeded: int = 0
    tree_sizes: tuple[int, ...] = field(default_factory=tuple)
    fallback: bool = False
    path_length_rad: float = 0.0
    raw_path_length_rad: float = 0.0
    shortcuts: int = 0
    shortcut_attempts: int = 0
    trajectory: TimedTrajectory | None = None
    seed: int | None = None
    endpoint_issue: str = ""
    profile: SearchProfile = field(default_factory=SearchProfile)

    @property
    def success(self) -> bool:
        """Whether a verified path was found (``status is PlanStatus.SOLVED``)."""
        return self.status is PlanStatus.SOLVED

    def summary(self) -> str:
        """One line: status, times, counts and length."""
        text = (
            f"{self.planner}: {self.status.value} in {self.planning_time_s:.3f} s "
            f"(search {self.search_time_s:.3f} s, check {self.check_time_s:.3f} s, "
            f"shortcut {self.shortcut_time_s:.3f} s), {self.iterations} iterations, "
            f"trees {list(self.tree_sizes)}"
        )
        if self.success:
            text += (
                f", path {len(self.path)} waypoints, {self.path_length_rad:.2f} rad "
                f"(raw {self.raw_path_length_rad:.2f} rad)"
            )
            if self.trajectory is not None:
                text += f", duration {self.trajectory.duration_s:.2f} s"
        return text


def path_length_rad(path: np.ndarray) -> float:
    """Joint-space length of a path, shape (k, nq): sum of Euclidean steps, radians."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
