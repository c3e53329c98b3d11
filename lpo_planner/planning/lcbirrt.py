"""LCBiRRT and LCBiRRT-LPO: constrained bidirectional RRT in the CVAE's latent space.

Paper Algorithm 1 (Latent Constrained Bi-RRT), with its path check CheckPathValid (Algorithm 2)
and MoveNodeZ (Algorithm 3). Nodes are x = (q, z): z is the latent vector, q the projected,
exactly checked configuration once the lazy check has seen it.

    z_init, z_goal <- E(q_init), E(q_goal)                           (encoder means)
    while not timeout:
        z_rand <- RandomConfigZ()            a validity-filtered prior sample (or the other root,
                                             with probability goal_bias: SampleStartGoal)
        x_a, res <- ConstrainedExtendZ(T_a, z_rand)          one latent step in Phi(z) space,
                                                             checked by the validity network only
        if res != Trapped:
            repeat x_new, res <- ConstrainedExtendZ(T_b, z_a) while res == Advanced
            if res == Reached:
                n <- n + 1
                CheckPathValid(T_a, x_a, n) and CheckPathValid(T_b, x_new, n); on a failure:
                    x_last <- GetLastValid(...); LatentJump(T, T_other, q_last); continue
                return path(T_a, T_b)
        with probability p_q: ConstrainedExtendQ(T_a, RandomConfigQ())
        if one tree is stuck (under 1 / stuck_ratio of the other's size; our addition):
            with probability p_q_stuck: ConstrainedExtendQ(T_small, q_target), q_target either
            RandomConfigQ() or, with probability p_stuck_local, a checked node of T_small
            plus Gaussian noise of stuck_local_rad per joint
        Swap(T_a, T_b)
        after fallback_replans rejected paths (our addition; off on the single arm):
            drop the trees, CBiRRT2 from start and goal for the rest of the time

CheckPathValid decodes, projects and checks each unchecked waypoint exactly (Coal), then each
unchecked edge by the discrete geodesic. Every ``interval``-th Reached event it runs local
path optimisation (LPO): an invalid waypoint is moved by MoveNodeZ (z <- z + gamma grad_z P,
at most N_max steps, stopping at the first exactly valid decode); an invalid edge is
interpolated on the manifold (InterpolateQ), each interpolant encoded and moved, and the
pieces checked. Otherwise (and always for plain LCBiRRT, ``interval`` = 0) the first invalid
waypoint or edge deletes its branch. One departure from the paper: LatentJump reaching the
other tree's node connects the trees at once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np
import torch
from scipy.special import ndtr, ndtri

from lpo_planner.learned.bundle import ScenarioModels
from lpo_planner.learned.latent_models import LatentModels
from lpo_planner.planning.base import (
    Planner,
    PlannerOptions,
    SearchContext,
    SearchOutcome,
    register_planner,
)
from lpo_planner.planning.cbirrt2 import CONFIGURATION_STEP_RAD, CBiRRT2, CBiRRT2Options, Extend
from lpo_planner.planning.geodesic import GeodesicResult, motion_valid
from lpo_planner.planning.profile import TimedNetworks
from lpo_planner.scenarios.definitions import Scenario
from lpo_planner.world.sdf import SignedDistanceField
from lpo_planner.world.voxelize import voxelize_boxes


@dataclass
class LCBiRRTOptions(PlannerOptions):
    """LCBiRRT(-LPO) settings; the settings every planner shares (projection, edge check,
    shortcutting) are ``PlannerOptions``.

    Attributes:
        interval: LPO on every interval-th Reached event (Algorithm 2, line 2: "n is divisible
            by interval"); 0 disables LPO, which is plain LCBiRRT (Algorithm 1 with the check
            of Algorithm 2's else branch only). LPO is expensive (many projections and edge
            checks), hence the interval (Section IV-B).
        gamma: MoveNodeZ step size gamma of Eq. (3) (Section V-A: 0.8).
        n_max: MoveNodeZ steps N_max (Algorithm 3, line 1; Section V-A: 10).
        latent_step: the ConstrainedExtendZ step (Algorithm 1, lines 7-11), a distance in
            Phi(z) space (Phi the standard normal CDF, applied per coordinate), where the prior
            N(0, I) is uniform: one step covers the same prior mass anywhere in the latent space.
        q_step_rad: configuration-space step of ConstrainedExtendQ and LatentJump (Algorithm 1,
            lines 16, 21 and 27), radians.
        p_q: probability of a ConstrainedExtendQ towards RandomConfigQ() per iteration
            (Algorithm 1, lines 25-27). A tree rooted in a tight spot (a start under the shelf)
            often cannot leave it by latent steps the validity network accepts; configuration-
            space steps free it, so this is larger than a rare escape move.
        goal_bias: probability that the random target is the other tree's root (SampleStartGoal,
            Algorithm 1, line 5).
        sample_batch: prior samples per validity-filtering batch of RandomConfigZ (Algorithm 1,
            line 6): one network call filters the whole batch, and later calls take the
            accepted samples from the buffer.
        validity_threshold: the validity network's probability V_xi(z_V, c, z) (Section IV-A)
            above which a latent vector counts as valid.
        interpolate_step_rad: spacing of InterpolateQ's interpolants (Algorithm 2, line 12),
            radians.
        stuck_ratio, p_q_stuck: our addition. When one tree has fewer than 1 / stuck_ratio of
            the other's live nodes, it also takes a ConstrainedExtendQ with probability
            p_q_stuck per iteration (stuck_ratio 0 disables it): a start boxed in under the
            shelf otherwise stays at a few nodes while the other tree grows.
        stuck_local_rad, p_stuck_local: our addition. A stuck tree's ConstrainedExtendQ aims,
            with probability p_stuck_local, at a uniformly drawn checked node of it plus
            N(0, stuck_local_rad^2) radians per joint instead of a uniform configuration
            (stuck_local_rad 0 disables it; ``_local_extend_q`` says why).
        fallback_replans: our addition. After this many rejected candidate paths (replans) the
            learned models are taken to mislead the search in this scene: the latent trees are
            dropped and CBiRRT2 plans from start and goal for the rest of the time limit
            (``PlanResult.fallback`` says so). 0 disables it (the paper's algorithm); None takes
            the scenario's default, ``Scenario.fallback_replans``.
        rejection_radius, rejection_edges: our addition, off by default (0). The latent
            vectors of nodes that the exact check refused (and, with ``rejection_edges``, of
            nodes whose edge it refused) are remembered for the query, and ConstrainedExtendZ
            does not step within ``rejection_radius`` (Phi space, as ``latent_step``) of one:
            where the validity network is wrong about a scene (one it never saw), the trees
            otherwise regrow into the same refused region after every replan.
    """

    interval: int = 0
    gamma: float = 0.8
    n_max: int = 10
    latent_step: float = 0.1
    q_step_rad: float = CONFIGURATION_STEP_RAD
    p_q: float = 0.1
    goal_bias: float = 0.05
    sample_batch: int = 1024
    validity_threshold: float = 0.5
    interpolate_step_rad: float = 0.25
    stuck_ratio: float = 3.0
    p_q_stuck: float = 1.0
    stuck_local_rad: float = 0.25
    p_stuck_local: float = 0.5
    fallback_replans: int | None = None
    rejection_radius: float = 0.0
    rejection_edges: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.stuck_ratio < 0 or not 0 <= self.p_q_stuck <= 1:
            raise ValueError(
                "stuck_ratio must be >= 0 and p_q_stuck in [0, 1], "
                f"got {self.stuck_ratio}, {self.p_q_stuck}"
            )
        if not self.rejection_radius >= 0:
            raise ValueError(f"rejection_radius must be >= 0, got {self.rejection_radius}")
        if self.fallback_replans is not None and (
            int(self.fallback_replans) != self.fallback_replans or self.fallback_replans < 0
        ):
            raise ValueError(
                f"fallback_replans must be an integer >= 0, got {self.fallback_replans!r}"
            )
        if not self.stuck_local_rad >= 0 or not 0 <= self.p_stuck_local <= 1:
            raise ValueError(
                f"stuck_local_rad must be >= 0 and p_stuck_local in [0, 1], got "
                f"{self.stuck_local_rad}, {self.p_stuck_local}"
            )
        if self.interval < 0:
            raise ValueError(f"interval must be >= 0 (0: no LPO), got {self.interval}")
        if not self.gamma > 0 or self.n_max < 1:
            raise ValueError(f"gamma must be > 0 and n_max >= 1, got {self.gamma}, {self.n_max}")
        if not 0 < self.latent_step < 1:
            raise ValueError(f"latent_step must lie in (0, 1) (Phi space), got {self.latent_step}")


class LatentTree:
    """Nodes (z, u = Phi(z), q or NaN, parent); branches can be deleted (marked dead)."""

    def __init__(self, z_root: np.ndarray, q_root: np.ndarray, capacity: int = 512) -> None:
        dz, nq = len(z_root), len(q_root)
        self.z = np.zeros((capacity, dz))
        self.u = np.zeros((capacity, dz))
        self.q = np.full((capacity, nq), np.nan)
        self.parent = np.full(capacity, -1)
        self.alive = np.zeros(capacity, dtype=bool)
        self.latent = np.zeros(capacity, dtype=bool)  # added by a latent step (q decoded later)
        self.edges: list[np.ndarray | None] = []  # the checked geodesic waypoints parent -> node
        self.n = 0
        self.add(z_root, -1, q_root)
        self.edges[0] = q_root[None]  # the root: a checked "edge" of its own configuration

    def _grow(self) -> None:
        for name in ("z", "u", "q", "parent", "alive", "latent"):
            a = getattr(self, name)
            setattr(self, name, np.concatenate([a, np.full_like(a, np.nan if name == "q" else 0)]))
        self.parent[self.n :] = -1

    def add(
        self,
        z: np.ndarray,
        parent: int,
        q: np.ndarray | None = None,
        edge: np.ndarray | None = None,
    ) -> int:
        """Add a node; ``edge`` is its checked incoming geodesic (parent -> node, (e, nq)), or
        None while unchecked."""
        if self.n == len(self.z):
            self._grow()
        i = self.n
        self.z[i], self.u[i], self.parent[i], self.alive[i] = z, ndtr(z), parent, True
        self.q[i] = np.nan if q is None else q
        self.latent[i] = q is None
        self.edges.append(edge)
        self.n += 1
        return i

    def set_edge(self, i: int, edge: np.ndarray | None) -> None:
        """Record node i's incoming edge as checked (its waypoints) or unchecked (None); a node's
        edge is checked exactly when ``edges[i] is not None``."""
        self.edges[i] = edge

    def dense_path(self, i: int) -> np.ndarray:
        """The checked waypoints root -> node i (every edge on the way must be checked)."""
        chain = self.path_to(i)
        parts = [self.q[chain[0]][None]] + [self.edges[j][1:] for j in chain[1:]]
        return np.vstack(parts)

    def set_z(self, i: int, z: np.ndarray) -> None:
        self.z[i], self.u[i] = z, ndtr(z)

    def nearest_u(self, u: np.ndarray) -> int:
        diff = self.u[: self.n] - u
        d = np.einsum("ij,ij->i", diff, diff)
        d[~self.alive[: self.n]] = np.inf
        return int(np.argmin(d))

    def nearest_checked_q(self, q: np.ndarray) -> int:
        d = np.sum((self.q[: self.n] - q) ** 2, axis=1)
        d[~self.alive[: self.n] | np.isnan(d)] = np.inf
        return int(np.argmin(d))

    def path_to(self, i: int) -> list[int]:
        """Node indices from the root to i."""
        out = []
        while i >= 0:
            out.append(i)
            i = int(self.parent[i])
        return out[::-1]

    def edge_origins(self, i: int) -> tuple[int, int]:
        """(latent, configuration-space) edges on the path root -> i, by how each node was
        added."""
        chain = self.path_to(i)[1:]
        latent = int(self.latent[chain].sum()) if chain else 0
        return latent, len(chain) - latent

    def delete_branch(self, i: int) -> None:
        """Mark node i and all its descendants dead (DeleteBranch)."""
        dead = np.zeros(self.n, dtype=bool)
        dead[i] = True
        parents = self.parent[: self.n]
        while True:
            new = self.alive[: self.n] & ~dead & (parents >= 0) & dead[np.maximum(parents, 0)]
            if not new.any():
                break
            dead |= new
        self.alive[: self.n] &= ~dead

    @property
    def size(self) -> int:
        return int(self.alive[: self.n].sum())


def _join(head: np.ndarray, tail: np.ndarray) -> np.ndarray:
    """Concatenate two waypoint lists, dropping the tail's first point if it repeats the head's
    last."""
    if np.allclose(head[-1], tail[0], atol=1e-9):
        tail = tail[1:]
    return np.concatenate([head, tail])


@register_planner
class LCBiRRT(Planner):
    """Latent Constrained Bi-RRT (paper Algorithm 1); LPO (Algorithms 2-3) when interval > 0.

    Args:
        scenario, boxes, options: as for every planner.
        models: the scenario's trained networks (CVAE, validity; distance for LPO).
        occupancy: the scene's occupancy grid (default: voxelised fixed + ``boxes``).
        sdf: its signed distance field (default: computed from ``occupancy``).
        grid_features: ``latent_models.encode_scene(models, occupancy, sdf)`` computed ahead (e.g.
            once per received map); default: encoded at the first ``prepare``.
    """

    name = "lcbirrt"
    options_type = LCBiRRTOptions

    def __init__(
        self,
        scenario: Scenario,
        boxes=(),
        options: LCBiRRTOptions | None = None,
        models: ScenarioModels | None = None,
        occupancy: np.ndarray | None = None,
        sdf: SignedDistanceField | None = None,
        grid_features: tuple[torch.Tensor, torch.Tensor | None] | None = None,
    ) -> None:
        super().__init__(scenario, boxes, options)
        if models is None or models.validity is None:
            raise ValueError(
                f"{self.name} needs the scenario's trained models (CVAE and validity network)"
            )
        if self.options.interval > 0 and models.distance is None:
            raise ValueError(f"{self.name} with LPO (interval > 0) needs the distance network")
        self.models = models
        self.occupancy = (
            voxelize_boxes(list(scenario.fixed_boxes) + list(self.boxes), scenario.grid)
            if occupancy is None
            else occupancy
        )
        self.sdf = (
            SignedDistanceField.from_occupancy(self.occupancy, scenario.grid)
            if sdf is None
            else sdf
        )
        self.grid_features = grid_features
        self._bound: LatentModels | None = None
        self._bound_key: bytes | None = None
        self._latent_dim = models.cvae.latent_dim
        self._buffer = np.zeros((0, self._latent_dim))
        self._rejected = np.zeros((0, self._latent_dim))  # refused nodes' u, this query

    def prepare(self, condition: np.ndarray, deadline_s: float | None = None) -> None:
        """Bind the networks to this scene and condition (grid features encoded once)."""
        key = np.asarray(condition, dtype=float).tobytes()
        if key != self._bound_key:
            self._bound = LatentModels(
                self.models, self.occupancy, self.sdf, condition, self.grid_features
            )
            self._bound_key = key
            self._buffer = np.zeros((0, self._latent_dim))

    # ------------------------------------------------------------------ sampling and steps
    def _random_z(self, rng: np.random.Generator) -> np.ndarray:
        """RandomConfigZ: a prior sample the validity network accepts (batched refills)."""
        for _ in range(20):
            if len(self._buffer):
                z, self._buffer = self._buffer[-1], self._buffer[:-1]
                return z
            z = rng.standard_normal((self.options.sample_batch, self._latent_dim))
            self._buffer = z[self._bound.valid_probability(z) > self.options.validity_threshold]
        return rng.standard_normal(self._latent_dim)  # the network accepts nothing: plain prior

    def _extend_z(self, tree: LatentTree, u_target: np.ndarray) -> tuple[Extend, int]:
        """ConstrainedExtendZ: one step of at most latent_step in Phi space, validity-net
        checked (and Trapped near a refused node, ``rejection_radius``)."""
        i_near = tree.nearest_u(u_target)
        diff = u_target - tree.u[i_near]
        dist = float(np.linalg.norm(diff))
        if dist < 1e-9:
            return Extend.REACHED, i_near
        step = self.options.latent_step
        reached = dist <= step
        u_new = u_target if reached else tree.u[i_near] + diff * (step / dist)
        radius = self.options.rejection_radius
        if len(self._rejected) and np.min(np.sum((self._rejected - u_new) ** 2, 1)) < radius**2:
            return Extend.TRAPPED, i_near
        z_new = ndtri(np.clip(u_new, 1e-9, 1 - 1e-9))
        if self._bound.valid_probability(z_new)[0] <= self.options.validity_threshold:
            return Extend.TRAPPED, i_near
        i_new = tree.add(z_new, i_near)
        return (Extend.REACHED if reached else Extend.ADVANCED), i_new

    def _project_checked(self, q_hat: np.ndarray, ctx: SearchContext) -> np.ndarray | None:
        q, ok = ctx.project(q_hat)
        return q if ok and ctx.checker.is_valid(q) else None

    def _edge_result(self, a: np.ndarray, b: np.ndarray, ctx: SearchContext) -> GeodesicResult:
        """The discrete geodesic check of a -> b."""
        o = self.options
        return motion_valid(
            ctx.checker, ctx.project, a, b, o.delta_rad, o.lam, deadline_s=ctx.deadline_s
        )

    def _edge(self, a: np.ndarray, b: np.ndarray, ctx: SearchContext) -> np.ndarray | None:
        """The discrete geodesic a -> b (its waypoints) when valid, else None."""
        result = self._edge_result(a, b, ctx)
        return result.waypoints if result.valid else None

    def _move_node_z(
        self, z: np.ndarray, ctx: SearchContext
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """MoveNodeZ (Algorithm 3): gradient ascent on the predicted distance, checked exactly.

        At most n_max times (line 1): z <- z + gamma grad_z P_psi(z_S, c, z) (line 2, Eq. (3)),
        decode and project (line 3), and return the first exactly valid (q, z) (lines 4-5);
        (None, z) when no step gives one (line 6) or the time limit passes.
        """
        ctx.stats.moved_waypoints += 1
        for _ in range(self.options.n_max):
            if ctx.expired():  # a move is up to n_max projections: stop at the time limit
                break
            z = z + self.options.gamma * self._bound.distance_gradient(z)
            q = self._project_checked(self._bound.decode(z)[0], ctx)
            if q is not None:
                ctx.stats.moves_succeeded += 1
                return q, z
        return None, z

    def _extend_q(
        self, tree: LatentTree, i_from: int, q_target: np.ndarray, ctx: SearchContext
    ) -> tuple[Extend, int]:
        """ConstrainedExtendQ / LatentJump: configuration-space steps (projected, checked,
        encoded)."""
        i, status = i_from, Extend.TRAPPED
        for _ in range(100):
            if ctx.expired():
                break
            q_old = tree.q[i]
            diff = q_target - q_old
            dist = float(np.linalg.norm(diff))
            if dist < 1e-6:
                return Extend.REACHED, i
            last = dist <= self.options.q_step_rad
            q_new = q_target if last else q_old + diff * (self.options.q_step_rad / dist)
            if not last:
                q_new, ok = ctx.project(q_new)
                if not ok or np.linalg.norm(q_target - q_new) >= dist:
                    break
            edge = self._edge(q_old, q_new, ctx)
            if edge is None:
                break
            i = tree.add(self._bound.encode(q_new)[0], i, q_new, edge)
            status = Extend.ADVANCED
            if last:
                return Extend.REACHED, i
        return status, i

    def _stuck_tree(self, t_a: LatentTree, t_b: LatentTree) -> LatentTree | None:
        """The tree with fewer than 1 / stuck_ratio of the other's live nodes, if any (None when
        stuck_ratio is 0 or the trees are balanced)."""
        ratio = self.options.stuck_ratio
        small, large = (t_a, t_b) if t_a.size <= t_b.size else (t_b, t_a)
        return small if ratio > 0 and small.size * ratio < large.size else None

    def _random_extend_q(
        self, tree: LatentTree, rng: np.random.Generator, ctx: SearchContext
    ) -> None:
        """ConstrainedExtendQ(tree, RandomConfigQ()): towards a projected random configuration."""
        q_rand = self.robot.random_configurations(rng, 1)[0]
        self._extend_q(tree, tree.nearest_checked_q(q_rand), ctx.project(q_rand)[0], ctx)

    def _local_extend_q(
        self, tree: LatentTree, rng: np.random.Generator, ctx: SearchContext
    ) -> None:
        """ConstrainedExtendQ(tree, x + noise) from a uniformly drawn checked node x (our
        addition).

        The target is x's configuration plus N(0, stuck_local_rad^2) per joint, clipped to the
        limits and projected. Uniform targets pull a boxed-in tree towards its Voronoi frontier,
        which faces the walls; a node drawn uniformly and a nearby target (expansive-space style)
        also try the narrow openings next to the tree's interior nodes.
        """
        checked = np.flatnonzero(tree.alive[: tree.n] & ~np.isnan(tree.q[: tree.n, 0]))
        i = int(rng.choice(checked))
        q_t = tree.q[i] + rng.normal(0.0, self.options.stuck_local_rad, self.robot.nq)
        q_t, ok = ctx.project(np.clip(q_t, self.robot.lower_rad, self.robot.upper_rad))
        if ok:
            self._extend_q(tree, i, q_t, ctx)

    # --------------------------------------------------------------------- path checking
    def _interpolate_q(
        self, a: np.ndarray, b: np.ndarray, ctx: SearchContext
    ) -> list[np.ndarray] | None:
        """InterpolateQ: projected linear interpolants between a and b (b excluded)."""
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / self.options.interpolate_step_rad)))
        out = []
        for t in np.arange(1, n) / n:
            q, ok = ctx.project(a + t * (b - a))
            if not ok:
                return None
            out.append(q)
        return out

    def _repair_edge(self, tree: LatentTree, i_parent: int, i: int, ctx: SearchContext) -> bool:
        """LPO of an invalid edge parent -> i (Algorithm 2, lines 11-17): InterpolateQ between
        the two configurations, MoveNodeZ(E(q_j)) of every interpolant, and an exact check of
        each sub-edge; on success the moved interpolants become nodes between parent and i."""
        points = self._interpolate_q(tree.q[i_parent], tree.q[i], ctx)
        if points is None:
            return False
        chain, prev = [], tree.q[i_parent]
        for q_j in points:
            if ctx.expired():  # a repair is many moves and edge checks: stop at the time limit
                return False
            # every interpolant is moved, valid or not (Algorithm 2): one gradient step pushes
            # the whole local path away from the obstacle the edge ran into
            q_move, z_move = self._move_node_z(self._bound.encode(q_j)[0], ctx)
            if q_move is None:
                return False
            edge = self._edge(prev, q_move, ctx)
            if edge is None:
                return False
            chain.append((z_move, q_move, edge))
            prev = q_move
        last = self._edge(prev, tree.q[i], ctx)
        if last is None:
            return False
        parent = i_parent
        for z_move, q_move, edge in chain:
            parent = tree.add(z_move, parent, q_move, edge)
        tree.parent[i] = parent
        tree.set_edge(i, last)
        return True

    def _remember_refused(self, tree: LatentTree, i: int) -> None:
        """Add node i's u to the rejection memory (``rejection_radius``; nothing when off)."""
        if self.options.rejection_radius > 0:
            self._rejected = np.vstack([self._rejected, tree.u[i]])

    def _check_path(
        self, tree: LatentTree, i_end: int, lpo: bool, ctx: SearchContext
    ) -> int | None:
        """CheckPathValid (Algorithm 2) on the path root -> i_end; returns None when valid, else
        the index of the node whose branch was deleted."""
        for i in tree.path_to(i_end)[1:]:
            if ctx.expired():
                return -1
            if np.isnan(tree.q[i, 0]):
                q = self._project_checked(self._bound.decode(tree.z[i])[0], ctx)
                if q is None and lpo:
                    q, z = self._move_node_z(tree.z[i], ctx)
                    if q is not None:
                        tree.set_z(i, z)
                if q is None:
                    self._remember_refused(tree, i)
                    tree.delete_branch(i)
                    return i
                tree.q[i] = q
            if tree.edges[i] is None:
                p = int(tree.parent[i])
                result = self._edge_result(tree.q[p], tree.q[i], ctx)
                if result.valid:
                    tree.set_edge(i, result.waypoints)
                elif not (lpo and self._repair_edge(tree, p, i, ctx)):
                    if self.options.rejection_edges:
                        self._remember_refused(tree, i)
                    tree.delete_branch(i)
                    return i
        return None

    def _timed_check(
        self, tree: LatentTree, i_end: int, lpo: bool, ctx: SearchContext
    ) -> int | None:
        """``_check_path`` with its time added to the path-check time (the paper's Fig. 6
        split)."""
        t0 = time.perf_counter()
        try:
            return self._check_path(tree, i_end, lpo, ctx)
        finally:
            ctx.stats.check_time_s += time.perf_counter() - t0

    # ---------------------------------------------------------------------------- search
    def _fallback(self, ctx: SearchContext, reason: str) -> SearchOutcome:
        """CBiRRT2 from start and goal for the rest of the time limit (``fallback_replans``, our
        addition, fired; ``reason`` goes into the result's message)."""
        ctx.stats.fallback = True
        shared = {f.name: getattr(self.options, f.name) for f in fields(PlannerOptions)}
        fallback = CBiRRT2(
            self.scenario, self.boxes, CBiRRT2Options(**shared, step_rad=self.options.q_step_rad)
        )
        out = fallback._search(ctx)
        return SearchOutcome(
            out.path, f"configuration-space fallback (CBiRRT2) after {reason}: {out.message}"
        )

    def _search(self, ctx: SearchContext) -> SearchOutcome:
        """The search with its network queries timed (``profile.TimedNetworks``)."""
        bound = self._bound
        self._bound = TimedNetworks(bound, ctx.stats)
        try:
            return self._search_trees(ctx)
        finally:
            self._bound = bound

    def _origins(self, ctx: SearchContext, ends) -> None:
        """Count the found path's edges by origin (``SearchStats.latent_edges`` / ``q_edges``);
        ``ends``: (tree, node) pairs whose root paths make up the path."""
        for tree, i in ends:
            latent, q = tree.edge_origins(i)
            ctx.stats.latent_edges += latent
            ctx.stats.q_edges += q

    def _search_trees(self, ctx: SearchContext) -> SearchOutcome:
        o, rng, bound = self.options, ctx.rng, self._bound
        self._buffer = np.zeros((0, self._latent_dim))  # no samples left from an earlier query
        self._rejected = np.zeros((0, self._latent_dim))
        z_start, z_goal = bound.encode(np.stack([ctx.start, ctx.goal]))
        t_a, t_b = LatentTree(z_start, ctx.start), LatentTree(z_goal, ctx.goal)
        a_is_start, reached_events = True, 0

        def outcome(path: np.ndarray, message: str) -> SearchOutcome:
            ctx.stats.tree_sizes = (t_a.size, t_b.size) if a_is_start else (t_b.size, t_a.size)
            return SearchOutcome(path, message)

        fallback_after = (
            self.scenario.fallback_replans if o.fallback_replans is None else o.fallback_replans
        )
        while not ctx.expired():
            if 0 < fallback_after <= ctx.stats.replans:
                return self._fallback(ctx, f"{ctx.stats.replans} replans")
            ctx.stats.iterations += 1
            if rng.random() < o.goal_bias:
                u_rand = t_b.u[0]
            else:
                u_rand = ndtr(self._random_z(rng))
            res, i_a = self._extend_z(t_a, u_rand)
            if res is not Extend.TRAPPED:
                res, i_b = self._extend_z(t_b, t_a.u[i_a])
                while res is Extend.ADVANCED and not ctx.expired():
                    res, i_b = self._extend_z(t_b, t_a.u[i_a])
                if res is Extend.REACHED:
                    reached_events += 1
                    lpo = o.interval > 0 and reached_events % o.interval == 0
                    connected = True
                    for tree, other, i_end in ((t_a, t_b, i_a), (t_b, t_a, i_b)):
                        bad = self._timed_check(tree, i_end, lpo, ctx)
                        if bad is None:
                            continue
                        connected = False
                        ctx.stats.replans += 1
                        if bad < 0:
                            break
                        i_last = int(tree.parent[bad])  # GetLastValid
                        j = other.nearest_checked_q(tree.q[i_last])
                        jump, i_new = self._extend_q(tree, i_last, other.q[j], ctx)  # LatentJump
                        if (
                            jump is Extend.REACHED
                            and self._timed_check(other, j, lpo, ctx) is None
                        ):
                            path = _join(tree.dense_path(i_new), other.dense_path(j)[::-1])
                            self._origins(ctx, ((tree, i_new), (other, j)))
                            start_side = tree is t_a if a_is_start else tree is t_b
                            return outcome(
                                path if start_side else path[::-1],
                                "LatentJump connected the trees",
                            )
                        break
                    if connected:
                        # the meeting nodes share z, but their q differ where one is a root (the
                        # true start / goal, not a decode) or was moved by LPO: check that bridge
                        head, tail = t_a.dense_path(i_a), t_b.dense_path(i_b)[::-1]
                        if np.linalg.norm(head[-1] - tail[0]) > 1e-9:
                            t0 = time.perf_counter()
                            bridge = self._edge(head[-1], tail[0], ctx)
                            ctx.stats.check_time_s += time.perf_counter() - t0
                            if bridge is None:
                                ctx.stats.replans += 1
                                t_a, t_b, a_is_start = t_b, t_a, not a_is_start
                                continue
                            head = _join(head, bridge)
                        path = _join(head, tail)
                        self._origins(ctx, ((t_a, i_a), (t_b, i_b)))
                        return outcome(
                            path if a_is_start else path[::-1],
                            f"trees connected after {ctx.stats.iterations} iterations",
                        )
            if rng.random() < o.p_q:  # ConstrainedExtendQ towards a random configuration
                self._random_extend_q(t_a, rng, ctx)
            stuck = self._stuck_tree(t_a, t_b)
            if (
                stuck is not None and rng.random() < o.p_q_stuck
            ):  # a boxed-in tree grows in q space
                if o.stuck_local_rad > 0 and rng.random() < o.p_stuck_local:
                    self._local_extend_q(stuck, rng, ctx)
                else:
                    self._random_extend_q(stuck, rng, ctx)
            t_a, t_b, a_is_start = t_b, t_a, not a_is_start
        return outcome(None, "time limit")


@dataclass
class LCBiRRTLPOOptions(LCBiRRTOptions):
    """LCBiRRT-LPO settings: LPO on every ``interval``-th Reached event (>= 1; default 5)."""

    interval: int = 5

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.interval < 1:
            raise ValueError(
                f"lcbirrt_lpo needs interval >= 1 (use lcbirrt for no LPO), got {self.interval}"
            )


@register_planner
class LCBiRRTLPO(LCBiRRT):
    """LCBiRRT with local path optimisation every ``interval``-th Reached event."""

    name = "lcbirrt_lpo"
    options_type = LCBiRRTLPOOptions
