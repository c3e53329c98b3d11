"""Manifold constraints h(q, c) = 0 with analytic Jacobians, and Newton-Raphson projection.

The paper's three constraints (section V-A), the row types of a scenario file's ``constraint``:

* ``OrientationConstraint`` (2 rows): one axis of a frame stays along a fixed world axis.
* ``ClosedChainConstraint`` (6 rows): the two hands hold a tray of condition c = (d1, d2, th).
* ``ClosedChainLevelConstraint`` (8 rows): the closed chain plus a level tray (normal up).

Projection is paper eq. (1): q <- q - lambda J(q)^+ h(q), iterated until ||h|| <= tolerance.
"""

from __future__ import annotations

import abc
import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from lpo_planner.kinematics.batched import BatchKinematics, jlog6, log6, skew
from lpo_planner.kinematics.robot import RobotModel


@functools.lru_cache(maxsize=16)
def _damping_eye(dim: int, damping: float) -> np.ndarray:
    """damping * I (dim x dim), made once per size (read-only: shared between calls)."""
    eye = damping * np.eye(dim)
    eye.flags.writeable = False
    return eye


def _solve_spd(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    """Solve a x = b for a small symmetric positive definite a by LAPACK dposv (Cholesky), which
    avoids numpy.linalg.solve's call overhead at this size."""
    _, x, info = dposv(a, b)
    return x, info


_LOCAL = pin.ReferenceFrame.LOCAL
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

TRAY_CONDITION_LOWER = np.array([0.2, 0.02, 0.0])
"""Lower bounds of c = (tray length d1 [m], handle length d2 [m], handle angle th [rad])."""
TRAY_CONDITION_UPPER = np.array([0.6, 0.1, np.pi / 2])
"""Upper bounds of c = (d1 [m], d2 [m], th [rad])."""


def _rot_x(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def hand_to_hand_transform(c: np.ndarray) -> pin.SE3:
    """Target transform T_c from the left hand TCP to the right hand TCP for condition c.

    l = d1 + 2 d2 cos(th), T_c = (Rx(pi - 2 th), [0, l sin th, l cos th]): c holds the tray length
    d1, handle length d2 and handle angle th of paper section V-A.
    """
    d1, d2, th = c
    length = d1 + 2.0 * d2 * np.cos(th)
    return pin.SE3(
        _rot_x(np.pi - 2.0 * th), np.array([0.0, length * np.sin(th), length * np.cos(th)])
    )


def tray_placement(c: np.ndarray) -> pin.SE3:
    """Pose of the tray centre in the left hand TCP frame: p = [0, d1/2 sin th, d2 + d1/2 cos th],
    R = Rx(-(pi/2 + th)). The tray is a 0.75 d1 x d1 x 0.01 m box; its normal is its local z."""
    d1, d2, th = c
    return pin.SE3(
        _rot_x(-(np.pi / 2 + th)),
        np.array([0.0, 0.5 * d1 * np.sin(th), d2 + 0.5 * d1 * np.cos(th)]),
    )


def tray_size_m(c: np.ndarray) -> np.ndarray:
    """Tray box edge lengths (0.75 d1, d1, 0.01) in metres."""
    return np.array([0.75 * c[0], c[0], 0.01])


class Constraint(abc.ABC):
    """Base class: an equality constraint h(q, c) = 0 on the configuration of ``robot``.

    Attributes:
        robot: the kinematic model (its ``data`` is used as scratch space).
        dim: number of constraint rows m.
        condition_lower, condition_upper: bounds of the condition c, shape (l,) (l may be 0).
        default_condition: a valid c, shape (l,).
    """

    dim: int = 0
    condition_lower = np.zeros(0)
    condition_upper = np.zeros(0)
    default_condition = np.zeros(0)

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot

    @property
    def condition_dim(self) -> int:
        """Size of the condition vector c."""
        return len(self.condition_lower)

    def check_condition(self, c) -> np.ndarray:
        """Return c as a float array, or raise ValueError naming what is wrong with it."""
        c = np.asarray([] if c is None else c, dtype=float).reshape(-1)
        if c.shape != (self.condition_dim,):
            raise ValueError(
                f"condition must have {self.condition_dim} values for {type(self).__name__}, "
                f"got {c.size}"
            )
        if not np.all(np.isfinite(c)):
            raise ValueError(f"condition contains NaN or infinite values: {c}")
        bad = (c < self.condition_lower - 1e-12) | (c > self.condition_upper + 1e-12)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ValueError(
                f"condition[{i}] = {c[i]:.6g} is outside "
                f"[{self.condition_lower[i]:.6g}, {self.condition_upper[i]:.6g}]"
            )
        return c

    @abc.abstractmethod
    def value_and_jacobian(self, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h(q, c), shape (m,), and dh/dq, shape (m, nq). Inputs are assumed validated."""

    def values_and_jacobians(self, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """h (n, m) and dh/dq (n, m, nq) for rows q (n, nq) and conditions c (n, l), unvalidated.
        One ``value_and_jacobian`` call per row here; the closed chains override it with
        stacked numpy arithmetic (``batch_kinematics``)."""
        pairs = [self.value_and_jacobian(qi, ci) for qi, ci in zip(q, c)]
        return (
            np.array([h for h, _ in pairs]).reshape(len(q), self.dim),
            np.array([j for _, j in pairs]).reshape(len(q), self.dim, self.robot.nq),
        )

    def value(self, q: np.ndarray, c: np.ndarray) -> np.ndarray:
        """h(q, c), shape (m,)."""
        return self.value_and_jacobian(q, c)[0]

    def residual(self, q, c=None) -> float:
        """||h(q, c)|| after validating q and c."""
        q = self.robot.check_configuration(q)
        c = self.check_condition(c)
        return float(np.linalg.norm(self.value(q, c)))


def _axis_rows(
    rotation: np.ndarray,
    jac_local: np.ndarray,
    local_axis: np.ndarray,
    skew_axis: np.ndarray,
    basis: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Stereographic chart of a frame axis around its world target (2 rows, single root).

    a = R u is the axis u of the frame in the world; a' = B a with the target as B's last row.
    The chart h = (a'_1, a'_2) / (1 + a'_3) is zero only at a = target (the flipped axis
    a = -target is the chart's pole, not a root). With the frame's body angular Jacobian J_w,
    da/dq = R (J_w x u) = -R [u]x J_w.

    Args:
        rotation: frame rotation R in the world, (3, 3).
        jac_local: the frame's LOCAL (body) Jacobian, (6, nq).
        local_axis: u, (3,); skew_axis: [u]x, (3, 3); basis: B, (3, 3).
    """
    br = basis @ rotation
    ab = br @ local_axis
    da = -br @ (skew_axis @ jac_local[3:])
    denom = 1.0 + ab[2]
    if denom == 0.0:  # exactly on the pole: h is not finite, which every check refuses
        with np.errstate(divide="ignore", invalid="ignore"):
            return _chart(ab, da, denom)
    return _chart(ab, da, denom)


def _chart(ab: np.ndarray, da: np.ndarray, denom: float) -> tuple[np.ndarray, np.ndarray]:
    """The chart's value (2,) and Jacobian (2, nq) from a' (3,), da'/dq (3, nq), 1 + a'_3."""
    h = ab[:2] / denom
    jac = (
        da[:2] / denom - (ab[:2] / denom**2)[:, None] * da[2]
    )  # outer product without np.outer's overhead
    return h, jac


def _basis_with_last(target: np.ndarray) -> np.ndarray:
    """An orthonormal 3x3 matrix whose last row is ``target`` (unit)."""
    t = target / np.linalg.norm(target)
    helper = np.array([1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, t)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(t, e1)
    return np.stack([e1, e2, t])


class OrientationConstraint(Constraint):
    """Keep ``local_axis`` of ``frame`` along ``world_axis`` (2 rows; scenario 1).

    The default keeps the hand TCP's x axis pointing up, so a held cup stays upright.
    """

    dim = 2

    def __init__(
        self,
        robot: RobotModel,
        frame: str | None = None,
        local_axis=(1.0, 0.0, 0.0),
        world_axis=(0.0, 0.0, 1.0),
    ) -> None:
        super().__init__(robot)
        self.frame = frame or robot.ee_frames[0]
        self.frame_id = robot.model.getFrameId(self.frame)
        self.local_axis = np.asarray(local_axis, dtype=float) / np.linalg.norm(local_axis)
        self.world_axis = np.asarray(world_axis, dtype=float) / np.linalg.norm(world_axis)
        self._basis = _basis_with_last(self.world_axis)
        self._skew = skew(self.local_axis)

    def value_and_jacobian(self, q, c):
        m, d = self.robot.model, self.robot.data
        pin.computeJointJacobians(m, d, q)
        rotation = pin.updateFramePlacement(m, d, self.frame_id).rotation
        jac = pin.getFrameJacobian(m, d, self.frame_id, _LOCAL)
        return _axis_rows(rotation, jac, self.local_axis, self._skew, self._basis)

    def axis_alignment(self, q) -> float:
        """Cosine between the constrained axis and its world target at q (1 = aligned)."""
        rot = self.robot.frame_pose(q, self.frame).rotation
        return float(self.world_axis @ (rot @ self.local_axis))


class ClosedChainConstraint(Constraint):
    """Both hands hold a tray: T_left^-1 T_right = T_c (6 rows; scenario 2).

    E = T_c^-1 T_left(q)^-1 T_right(q), h = log6(E) (linear part, then angular). With body
    Jacobians J_l, J_r of the hand frames, the body velocity of E is J_r - Ad(M_lr^-1) J_l
    (M_lr = T_left^-1 T_right), so dh/dq = Jlog6(E) (J_r - Ad(M_lr^-1) J_l).
    """

    dim = 6
    condition_lower = TRAY_CONDITION_LOWER
    condition_upper = TRAY_CONDITION_UPPER
    default_condition = np.array([0.4, 0.06, np.pi / 4])

    def __init__(
        self,
        robot: RobotModel,
        frames: tuple[str, str] | None = None,
        condition_lower=None,
        condition_upper=None,
        default_condition=None,
    ) -> None:
        """``frames``: the left and right hand frames (default: the robot's two TCP frames);
        the condition bounds and default default to the class's (``TRAY_CONDITION_*``)."""
        super().__init__(robot)
        if frames is None:
            if len(robot.ee_frame_ids) != 2:
                raise ValueError(
                    "a closed chain needs a robot with two hands, "
                    f"{robot.name} has {len(robot.ee_frame_ids)}"
                )
            self.left_id, self.right_id = robot.ee_frame_ids
        else:
            self.left_id, self.right_id = (robot.model.getFrameId(f) for f in frames)
        for name, value in (
            ("condition_lower", condition_lower),
            ("condition_upper", condition_upper),
            ("default_condition", default_condition),
        ):
            if value is not None:
                setattr(self, name, np.asarray(value, dtype=float))
        self._batch = BatchKinematics(
            robot.model, [self.left_id, self.right_id]
        )  # values_and_jacobians
        self._cache_c: np.ndarray | None = None
        self._cache_key: bytes | None = None

    def _set_condition(self, c: np.ndarray) -> None:
        """Cache what depends on c only: T_c^-1 and the tray normal in the left hand frame."""
        key = np.asarray(c, dtype=float).tobytes()  # cheaper than np.array_equal per call
        if key != self._cache_key:
            self._cache_key = key
            self._cache_c = np.array(c, dtype=float)
            self._tc_inv = hand_to_hand_transform(c).inverse()
            self._tray_normal = tray_placement(c).rotation[:, 2].copy()
            self._tray_skew = skew(self._tray_normal)

    def _chain_rows(self, q, c) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """h, dh/dq of the chain, plus the left hand rotation and body Jacobian for reuse."""
        self._set_condition(c)
        m, d = self.robot.model, self.robot.data
        pin.computeJointJacobians(m, d, q)
        m_l = pin.updateFramePlacement(m, d, self.left_id)
        m_r = pin.updateFramePlacement(m, d, self.right_id)
        m_lr = m_l.actInv(m_r)
        err = self._tc_inv * m_lr
        jl = pin.getFrameJacobian(m, d, self.left_id, _LOCAL)
        jr = pin.getFrameJacobian(m, d, self.right_id, _LOCAL)
        jac = pin.Jlog6(err) @ (jr - m_lr.inverse().action @ jl)
        return pin.log6(err).vector, jac, m_l.rotation, jl

    def value_and_jacobian(self, q, c):
        return self._chain_rows(q, c)[:2]

    def _chain_rows_batch(self, q: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, ...]:
        """``_chain_rows`` for rows q (n, nq), c (n, 3): h (n, 6), dh/dq (n, 6, nq), the left hand
        rotations (n, 3, 3) and LOCAL Jacobians (n, 6, nq)."""
        rot, pos, jac = self._batch.frames(q)
        r_l, r_r, j_l, j_r = rot[:, 0], rot[:, 1], jac[:, 0], jac[:, 1]
        r_lr = r_l.transpose(0, 2, 1) @ r_r  # M_lr = T_left^-1 T_right
        p_lr = np.einsum("nji,nj->ni", r_l, pos[:, 1] - pos[:, 0])
        # T_c^-1 per row: T_c = (Rx(pi - 2 th), [0, l sin th, l cos th]), l = d1 + 2 d2 cos th
        d1, d2, th = c[:, 0], c[:, 1], c[:, 2]
        length, a = d1 + 2.0 * d2 * np.cos(th), np.pi - 2.0 * th
        r_c = np.zeros((len(q), 3, 3))
        r_c[:, 0, 0], r_c[:, 1, 1], r_c[:, 2, 2] = 1.0, np.cos(a), np.cos(a)
        r_c[:, 1, 2], r_c[:, 2, 1] = -np.sin(a), np.sin(a)
        p_c = np.stack([np.zeros_like(th), length * np.sin(th), length * np.cos(th)], 1)
        r_e = r_c.transpose(0, 2, 1) @ r_lr  # E = T_c^-1 M_lr
        p_e = np.einsum("nji,nj->ni", r_c, p_lr - p_c)
        # Ad(M_lr^-1) = [[R^T, [-R^T p]x R^T], [0, R^T]]
        rt = r_lr.transpose(0, 2, 1)
        ad = np.zeros((len(q), 6, 6))
        ad[:, :3, :3], ad[:, 3:, 3:] = rt, rt
        ad[:, :3, 3:] = skew(-np.einsum("nij,nj->ni", rt, p_lr)) @ rt
        return log6(r_e, p_e), jlog6(r_e, p_e) @ (j_r - ad @ j_l), r_l, j_l

    def values_and_jacobians(self, q, c):
        return self._chain_rows_batch(
            np.asarray(q, dtype=float), np.asarray(c, dtype=float).reshape(-1, 3)
        )[:2]


class ClosedChainLevelConstraint(ClosedChainConstraint):
    """Closed chain plus a level tray: the tray normal points up (8 rows; scenario 3)."""

    dim = 8

    def __init__(self, robot: RobotModel, *args, **kwargs) -> None:
        super().__init__(robot, *args, **kwargs)
        self._basis = _basis_with_last(np.array([0.0, 0.0, 1.0]))

    def value_and_jacobian(self, q, c):
        h6, j6, rotation, jl = self._chain_rows(q, c)
        # Tray normal in the left TCP frame: Rx(-(pi/2 + th)) e_z, cached per condition.
        h2, j2 = _axis_rows(rotation, jl, self._tray_normal, self._tray_skew, self._basis)
        return np.concatenate([h6, h2]), np.vstack([j6, j2])

    def values_and_jacobians(self, q, c):
        c = np.asarray(c, dtype=float).reshape(-1, 3)
        h6, j6, rotation, jl = self._chain_rows_batch(np.asarray(q, dtype=float), c)
        # _axis_rows on stacks; tray normal in the left TCP frame u = Rx(-(pi/2 + th)) e_z
        a = -(np.pi / 2 + c[:, 2])
        u = np.stack([np.zeros_like(a), -np.sin(a), np.cos(a)], 1)
        br = self._basis @ rotation
        ab = np.einsum("nij,nj->ni", br, u)
        da = -br @ (skew(u) @ jl[:, 3:])
        denom = 1.0 + ab[:, 2]
        h2 = ab[:, :2] / denom[:, None]
        j2 = (
            da[:, :2] / denom[:, None, None]
            - (ab[:, :2] / denom[:, None] ** 2)[:, :, None] * da[:, 2][:, None, :]
        )
        return np.concatenate([h6, h2], 1), np.concatenate([j6, j2], 1)


@dataclass(frozen=True)
class ProjectionResult:
    """Outcome of a Newton-Raphson projection.

    Attributes:
        q: the last iterate, shape (nq,), radians.
        converged: ||h(q)|| <= tolerance and q inside the joint limits.
        iterations: Newton steps taken.
        residual: ||h(q)|| at the end.
        reason: "converged", "max_iterations" or "diverged".
    """

    q: np.ndarray
    converged: bool
    iterations: int
    residual: float
    reason: str


def _newton_step(
    q: np.ndarray,
    h: np.ndarray,
    jac: np.ndarray,
    eye: np.ndarray,
    step: float,
    max_step_rad: float,
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """One step of eq. (1) from q (nq,) with h (m,), J (m, nq):
    q - step J^T (J J^T + damping I)^-1 h, its largest joint change capped at ``max_step_rad``,
    clipped to [lower, upper]."""
    jjt = jac @ jac.T
    y, info = _solve_spd(jjt + eye, h)
    if info != 0:  # singular even with damping: least squares
        y = np.linalg.lstsq(jjt, h, rcond=None)[0]
    dq = jac.T @ y
    biggest = abs(dq).max()
    if biggest > max_step_rad:
        dq *= max_step_rad / biggest
    return (q - step * dq).clip(lower, upper)


def _stacked_step(
    q: np.ndarray,
    h: np.ndarray,
    jac: np.ndarray,
    eye: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """``_newton_step`` (step 1, max_step_rad pi) on stacks: q (n, nq), h (n, m), J (n, m, nq)."""
    jjt = jac @ jac.transpose(0, 2, 1) + eye
    try:
        y = np.linalg.solve(jjt, h[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:  # a singular row: least squares for each, as project does
        y = np.array([np.linalg.lstsq(a, b, rcond=None)[0] for a, b in zip(jjt, h)])
    dq = np.einsum("nmq,nm->nq", jac, y)
    biggest = np.abs(dq).max(1)
    dq *= np.minimum(1.0, np.pi / biggest)[:, None]  # project's max_step_rad
    return (q - dq).clip(lower, upper)


def _newton_loop(
    constraint: Constraint,
    q: np.ndarray,
    c: np.ndarray,
    tolerance: float,
    max_iterations: int,
    step: float,
    eye: np.ndarray,
    max_step_rad: float,
    check_last: bool = True,
) -> tuple[np.ndarray, bool, int, float]:
    """The Newton-Raphson projection loop of one configuration: eq. (1) from q (nq,), radians,
    inside the joint limits, until ||h|| <= tolerance, a non-finite h, or ``max_iterations`` steps.

    Returns (q, converged, iterations, ||h||); iterations is ``max_iterations`` unless it
    converged. ``check_last=False`` skips the evaluation after the last step (a caller that only
    wants the iterate: converged is then False and ||h|| the one before that step)."""
    lower, upper = constraint.robot.lower_rad, constraint.robot.upper_rad
    norm = math.inf
    for it in range(max_iterations + 1):
        if it == max_iterations and not check_last:
            break
        h, jac = constraint.value_and_jacobian(q, c)
        norm = math.sqrt(
            h @ h
        )  # a dot product: np.linalg.norm costs microseconds of overhead here
        if norm <= tolerance:
            return q, True, it, norm
        if not math.isfinite(norm) or it == max_iterations:
            break
        q = _newton_step(q, h, jac, eye, step, max_step_rad, lower, upper)
    return q, False, max_iterations, norm


def project(
    constraint: Constraint,
    q0: np.ndarray,
    c: np.ndarray | None = None,
    tolerance: float = 1e-4,
    max_iterations: int = 100,
    step: float = 1.0,
    damping: float = 1e-10,
    max_step_rad: float = np.pi,
    validate: bool = True,
) -> ProjectionResult:
    """Project q0 onto the manifold h(q, c) = 0 by paper eq. (1) (``_newton_loop``).

    Each step solves dq = J^T (J J^T + damping I)^-1 h (the least-norm step, J^+ h), limits
    its largest joint change to ``max_step_rad`` and applies q <- q - step dq; iterates are
    clipped to the joint limits, so a converged result always lies within them.

    Args:
        constraint: the constraint h.
        q0: start configuration, shape (nq,), radians.
        c: condition, shape (l,) (None for none).
        tolerance: convergence threshold on ||h|| (metres and radians mixed, the paper's epsilon).
        max_iterations: Newton step cap.
        step: lambda of eq. (1).
        damping: Tikhonov term keeping the solve defined near singularities.
        max_step_rad: cap on the largest joint change of one step.
        validate: check shapes and values of q0 and c (planners pass False in hot loops).
    """
    robot = constraint.robot
    if validate:
        q0 = robot.check_configuration(q0, "q0")
        c = constraint.check_condition(c)
    elif c is None:
        c = constraint.default_condition
    q = np.asarray(q0, dtype=float).clip(robot.lower_rad, robot.upper_rad)
    q, converged, iterations, norm = _newton_loop(
        constraint,
        q,
        c,
        tolerance,
        max_iterations,
        step,
        _damping_eye(constraint.dim, damping),
        max_step_rad,
    )
    reason = (
        "converged" if converged else "diverged" if not math.isfinite(norm) else "max_iterations"
    )
    return ProjectionResult(q, converged, iterations, norm, reason)


@dataclass(frozen=True)
class RowsProjection:
    """Outcome of ``project_rows``, one entry per row.

    Attributes:
        q: the last iterates, shape (n, nq), radians, within the joint limits.
        converged: (n,) bool, ||h(q)|| <= tolerance.
        iterations: (n,) Newton steps taken.
    """

    q: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray


def _newton_rows(
    constraint: Constraint,
    q0: np.ndarray,
    c: np.ndarray,
    tolerance: float,
    max_iterations: int,
    serial_below: int,
    check_last: bool = True,
) -> RowsProjection:
    """``_newton_loop`` (``project``'s defaults: step 1, damping 1e-10, step cap pi) for every row
    of q0 (n, nq), radians, with condition c[i] (n, l): all rows still iterating step together
    (``Constraint.values_and_jacobians``) while at least ``serial_below`` of them do, then each
    of the rest runs ``_newton_loop`` for the steps it has left. A stacked evaluation has a fixed
    cost (a fraction of a millisecond on the dual arm) plus a few microseconds a row, one row's
    own costs tens of microseconds: stacking pays for many rows only. Gives ``project``'s
    results to rounding."""
    robot = constraint.robot
    lower, upper = robot.lower_rad, robot.upper_rad
    q = np.asarray(q0, dtype=float).reshape(-1, robot.nq).clip(lower, upper)
    n = len(q)
    converged = np.zeros(n, dtype=bool)
    iterations = np.full(n, max_iterations)
    eye = _damping_eye(constraint.dim, 1e-10)
    active = np.arange(n)
    for it in range(max_iterations + 1):
        if len(active) < serial_below:  # the rest row by row, each for the steps it has left
            for i in active:
                q[i], converged[i], k, _ = _newton_loop(
                    constraint,
                    q[i],
                    c[i],
                    tolerance,
                    max_iterations - it,
                    1.0,
                    eye,
                    np.pi,
                    check_last,
                )
                iterations[i] = it + k
            break
        if it == max_iterations and not check_last:
            break
        h, jac = constraint.values_and_jacobians(q[active], c[active])
        norm = np.sqrt(np.sum(h * h, 1))
        done = norm <= tolerance
        converged[active[done]], iterations[active[done]] = True, it
        go = ~done & np.isfinite(norm)
        if it == max_iterations or not go.any():
            break
        active = active[go]
        q[active] = _stacked_step(q[active], h[go], jac[go], eye, lower, upper)
    return RowsProjection(q, converged, iterations)


STACKED_NEWTON_MIN_ROWS = 128
"""``newton_iterates`` steps its rows together while at least this many still iterate (about
where the two ways cost the same on the dual arm: a planner's single-row validity queries stay
row by row)."""


def newton_iterates(
    constraint: Constraint, q0: np.ndarray, c: np.ndarray | None, steps: int
) -> np.ndarray:
    """The iterates after ``steps`` Newton steps of ``project`` (paper eq. 1, default settings;
    fewer where it converges sooner) from each row of q0 (n, nq), radians; c (l,) for all rows
    or (n, l) per row. Returns q0's shape, within the joint limits: a cheap look at where the
    projection is heading. ``_newton_rows`` without the evaluation after the last step, rows
    stacked from ``STACKED_NEWTON_MIN_ROWS`` on; ``project``'s iterates (``max_iterations=steps``)
    to rounding."""
    q = np.atleast_2d(np.asarray(q0, dtype=float))
    shape, q = q.shape, q.reshape(-1, constraint.robot.nq)
    n = len(q)
    if c is None or constraint.condition_dim == 0:
        c = np.tile(constraint.default_condition, (n, 1))
    else:
        c = np.asarray(c, dtype=float)
        c = np.tile(c, (n, 1)) if c.ndim == 1 else c.reshape(n, -1)
    rows = _newton_rows(constraint, q, c, 1e-4, steps, STACKED_NEWTON_MIN_ROWS, check_last=False)
    return rows.q.reshape(shape)


SERIAL_PROJECTION_ROWS = 32
"""``project_rows`` steps its rows together while at least this many still iterate, then ends
the rest one by one (``_newton_rows``): the crossover of a stacked dual-arm evaluation's fixed
cost against one row's own."""


def project_rows(
    constraint: Constraint,
    q0: np.ndarray,
    c: np.ndarray,
    tolerance: float = 1e-4,
    max_iterations: int = 100,
    serial_below: int = SERIAL_PROJECTION_ROWS,
) -> RowsProjection:
    """``project`` (paper eq. 1, default step, damping and step cap) of every row of q0 (n, nq),
    radians, with condition c[i] (n, l), all rows stepping together
    (``Constraint.values_and_jacobians``) while ``serial_below`` or more still iterate
    (``_newton_rows``). Gives ``project``'s results to rounding (tested); for the many
    projections of data generation."""
    n = len(np.asarray(q0).reshape(-1, constraint.robot.nq))
    c = np.asarray(c, dtype=float).reshape(n, constraint.condition_dim)
    return _newton_rows(constraint, q0, c, tolerance, max_iterations, serial_below)


class PointPositionConstraint(Constraint):
    """A point fixed in a robot frame sits at a world target (3 rows): R p_local + t - target.

    Used to place the hand (or the tray centre) when sampling start and goal configurations.
    dh/dq = R (J_v - [p_local]x J_w) with the frame's body Jacobian (J_v; J_w).
    """

    dim = 3

    def __init__(
        self, robot: RobotModel, frame: str, target_m, local_point_m=(0.0, 0.0, 0.0)
    ) -> None:
        super().__init__(robot)
        self.frame_id = robot.model.getFrameId(frame)
        self.target_m = np.asarray(target_m, dtype=float)
        self.local_point_m = np.asarray(local_point_m, dtype=float)
        self._skew = skew(self.local_point_m)

    def value_and_jacobian(self, q, c):
        m, d = self.robot.model, self.robot.data
        pin.computeJointJacobians(m, d, q)
        pose = pin.updateFramePlacement(m, d, self.frame_id)
        jac = pin.getFrameJacobian(m, d, self.frame_id, _LOCAL)
        h = pose.rotation @ self.local_point_m + pose.translation - self.target_m
        return h, pose.rotation @ (jac[:3] - self._skew @ jac[3:])


class StackedConstraint(Constraint):
    """Several constraints on the same robot and condition, rows stacked in order."""

    def __init__(self, parts: list[Constraint]) -> None:
        super().__init__(parts[0].robot)
        self.parts = parts
        self.dim = sum(p.dim for p in parts)
        main = max(parts, key=lambda p: p.condition_dim)
        self.condition_lower, self.condition_upper = main.condition_lower, main.condition_upper
        self.default_condition = main.default_condition

    def value_and_jacobian(self, q, c):
        rows = [p.value_and_jacobian(q, c) for p in self.parts]
        return np.concatenate([h for h, _ in rows]), np.vstack([j for _, j in rows])
