"""Time parameterisation of a waypoint path within joint velocity and acceleration limits.

The trajectory model (what ``TimedTrajectory.check_limits`` checks, recomputed from times and
positions alone): the waypoints q_0 .. q_{k-1} are reached at times t_0 = 0 < t_1 < ... with
segment durations dt_i = t_{i+1} - t_i; the segment velocity is

    w_i = (q_{i+1} - q_i) / dt_i,                                  i = 0 .. k-2,

the robot is at rest before the start and after the end (w_{-1} = w_{k-1} = 0), and the
acceleration at waypoint i is the finite difference between the neighbouring segment
velocities over the time between the segments' midpoints (the second derivative of the parabola
through three samples; from rest it is exactly the constant acceleration covering the segment)

    a_i = (w_i - w_{i-1}) / tau_i,   tau_i = (dt_{i-1} + dt_i) / 2   (dt_{-1} = dt_{k-1} = 0).

The limits hold when |w_ij| <= v_j and |a_ij| <= a_j for every joint j (limits scaled by their
factors). Reported waypoint velocities are the three-point parabola slopes
v_i = (w_{i-1} dt_i + w_i dt_{i-1}) / (dt_{i-1} + dt_i), zero at both ends (a convex combination
of the segment velocities, hence within the limits); reported accelerations are the a_i.

``time_parameterize`` finds the durations by a 1-D TOPP along the path's arc length s (the
classic numerical-integration scheme with x = sdot^2 and path acceleration u = sddot, so that
x_{i+1} = x_i + 2 u (s_{i+1} - s_i)):

1. tangent q'_i and curvature q''_i at each waypoint by central differences in s; the
   joint accelerations are qdd = q' u + q'' x, the joint velocities q' sdot;
2. a speed ceiling x_max_i: velocity limits (also on both adjacent segment directions, so the
   segment velocities stay within them) and |q''_ij| x <= a_j (u = 0 is then feasible);
   x_max = 0 at both ends (rest);
3. backward pass (from the rest at the end, decelerating as hard as allowed) then forward pass
   (from rest at the start, accelerating as hard as allowed, under the backward profile);
   the allowed u at a waypoint is the interval where |q'_ij u + q''_ij x| <= a_j for all j;
4. dt_i = 2 (s_{i+1} - s_i) / (sdot_i + sdot_{i+1}); where the finite-difference accelerations of
   the result still exceed a limit (the scheme is explicit Euler), the ceiling at the violating
   waypoints is lowered by the excess and the passes rerun (``max_refinements`` times);
5. whatever excess remains is removed by scaling every duration by sqrt(max |a_ij| / a_j)
   (accelerations scale as 1 / alpha^2 under dt -> alpha dt), so the result always passes.

On a straight segment the scheme is exact bang-bang (finite differences of a constant
acceleration are exact); at a corner of the path it slows down to about
sqrt(a ds / angle). On a dense path (0.05 rad steps, as the planners return) the samples are
close enough for a spline executor (ROS joint trajectory controllers) to stay near these
bounds between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LIMIT_TOLERANCE = 1e-6
"""Relative slack of ``check_limits`` (floating-point round-off only)."""
DISTINCT_RAD = 1e-9
"""Waypoints within this (largest joint change, radians) of the last one kept are one point of
the trajectory: so short a segment times to a duration that the sum of the times cannot hold in
floating point, which turns its velocity and acceleration into noise or infinities."""


def distinct_waypoints(path: np.ndarray, tol_rad: float = DISTINCT_RAD) -> np.ndarray:
    """``path`` (k, nq) without the waypoints within ``tol_rad`` of the last one kept, shape
    (k', nq). The last waypoint (the goal) stays exactly: it replaces a kept waypoint within
    ``tol_rad`` of it."""
    q = np.asarray(path, dtype=float)
    if len(q) < 2 or np.all(np.max(np.abs(np.diff(q, axis=0)), axis=1) > tol_rad):
        return q
    kept = [0]
    for i in range(1, len(q)):
        if np.max(np.abs(q[i] - q[kept[-1]])) > tol_rad:
            kept.append(i)
    if len(kept) > 1:
        kept[-1] = len(q) - 1
    return q[kept]


@dataclass(frozen=True)
class LimitCheck:
    """Outcome of ``TimedTrajectory.check_limits``; truthy exactly when ``ok``.

    Attributes:
        ok: every check passed.
        reason: "within limits" or the first failed check.
        max_velocity_ratio: max over samples and joints of |velocity| / limit.
        max_acceleration_ratio: max over samples and joints of |acceleration| / limit.
    """

    ok: bool
    reason: str
    max_velocity_ratio: float
    max_acceleration_ratio: float

    def __bool__(self) -> bool:
        return self.ok


def _segment_velocities(positions: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """w_i, shape (k-1, nq)."""
    return np.diff(positions, axis=0) / np.diff(times_s)[:, None]


def _waypoint_accelerations(w: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """a_i = (w_i - w_{i-1}) / tau_i with rest before and after, shape (k, nq)."""
    nq = w.shape[1]
    padded_w = np.vstack([np.zeros((1, nq)), w, np.zeros((1, nq))])
    padded_dt = np.concatenate([[0.0], dt, [0.0]])
    tau = 0.5 * (padded_dt[:-1] + padded_dt[1:])
    return np.diff(padded_w, axis=0) / tau[:, None]


def _waypoint_velocities(w: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Three-point parabola slopes at interior waypoints, zero at the ends, shape (k, nq)."""
    nq = w.shape[1]
    v = np.zeros((len(w) + 1, nq))
    if len(w) >= 2:
        d0, d1 = dt[:-1, None], dt[1:, None]
        v[1:-1] = (w[:-1] * d1 + w[1:] * d0) / (d0 + d1)
    return v


@dataclass(frozen=True)
class TimedTrajectory:
    """A path with timestamps, velocities and accelerations (the model in the module docstring).

    Attributes:
        times_s: sample times, shape (k,), strictly increasing from 0, seconds.
        positions: shape (k, nq), radians.
        velocities: shape (k, nq), rad/s; zero at the first and last sample.
        accelerations: shape (k, nq), rad/s^2.
        velocity_limits_rad_s: the (scaled) limits it was built for, shape (nq,).
        acceleration_limits_rad_s2: the (scaled) limits it was built for, shape (nq,).
        joint_names: names in configuration order (may be empty).
        jerk_limits_rad_s3: None for the finite-difference model above; set (shape (nq,)) for
            a jerk-limited trajectory (``smoothing.smooth``), whose model is the C2 piecewise
            quintic through the samples' positions, velocities and accelerations.
    """

    times_s: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    velocity_limits_rad_s: np.ndarray
    acceleration_limits_rad_s2: np.ndarray
    joint_names: tuple[str, ...] = ()
    jerk_limits_rad_s3: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        """Time of the last sample, seconds."""
        return float(self.times_s[-1]) if len(self.times_s) else 0.0

    def _check_quintic(self, tolerance: float) -> LimitCheck:
        """The jerk-limited model's check: the piecewise quintic's peaks (``smoothing.peaks``)
        keep velocity, acceleration and jerk within their limits, and it ends at rest."""
        from lpo_planner.planning.smoothing import peaks  # the model lives there

        v, a, j = peaks(self)
        ratios = [
            float(np.max(x / np.asarray(limit, float)))
            for x, limit in (
                (v, self.velocity_limits_rad_s),
                (a, self.acceleration_limits_rad_s2),
                (j, self.jerk_limits_rad_s3),
            )
        ]
        if np.any(self.accelerations[[0, -1]] != 0.0):
            return LimitCheck(
                False, "a jerk-limited trajectory starts and ends at rest", *ratios[:2]
            )
        for name, ratio in zip(("velocity", "acceleration", "jerk"), ratios):
            if ratio > 1.0 + tolerance:
                return LimitCheck(False, f"{name} reaches {ratio:.3f} of its limit", *ratios[:2])
        return LimitCheck(True, "within limits", *ratios[:2])

    def check_limits(self, tolerance: float = LIMIT_TOLERANCE) -> LimitCheck:
        """Recompute segment velocities and waypoint accelerations from times and positions and
        check them, and the stored arrays, against the limits (relative slack ``tolerance``).

        Also checks shapes, that times start at 0 and strictly increase, and that the
        trajectory starts and ends at rest.
        """
        t, q = np.asarray(self.times_s, float), np.asarray(self.positions, float)
        vel, acc = np.asarray(self.velocities, float), np.asarray(self.accelerations, float)
        vmax, amax = (
            np.asarray(self.velocity_limits_rad_s, float),
            np.asarray(self.acceleration_limits_rad_s2, float),
        )
        k = len(t)
        if k == 0 or q.shape != (k, len(vmax)) or vel.shape != q.shape or acc.shape != q.shape:
            return LimitCheck(
                False,
                f"inconsistent shapes: times {t.shape}, positions {q.shape}, "
                f"velocities {vel.shape}, accelerations {acc.shape}",
                np.inf,
                np.inf,
            )
        if not all(np.all(np.isfinite(x)) for x in (t, q, vel, acc)):
            return LimitCheck(False, "non-finite values", np.inf, np.inf)
        if t[0] != 0.0:
            return LimitCheck(False, f"times start at {t[0]} s, not 0", np.inf, np.inf)
        if k > 1 and not np.all(np.diff(t) > 0.0):
            i = int(np.argmin(np.diff(t)))
            return LimitCheck(
                False, f"times do not strictly increase at sample {i + 1}", np.inf, np.inf
            )
        if np.any(vel[0] != 0.0) or np.any(vel[-1] != 0.0):
            return LimitCheck(
                False, "the trajectory does not start and end at rest", np.inf, np.inf
            )
        if k == 1:
            ok = bool(np.all(acc == 0.0))
            return LimitCheck(
                ok, "within limits" if ok else "a single sample must not accelerate", 0.0, 0.0
            )
        if self.jerk_limits_rad_s3 is not None:
            return self._check_quintic(tolerance)
        w = _segment_velocities(q, t)
        a = _waypoint_accelerations(w, np.diff(t))
        v_ratio = float(max(np.max(np.abs(w) / vmax), np.max(np.abs(vel) / vmax)))
        a_ratio = float(max(np.max(np.abs(a) / amax), np.max(np.abs(acc) / amax)))
        if np.any(np.abs(acc - a) > tolerance * amax) or np.any(
            np.abs(vel) > (1.0 + tolerance) * vmax
        ):
            return LimitCheck(
                False,
                "stored accelerations differ from the finite differences of the samples "
                "(or stored velocities exceed the limits)",
                v_ratio,
                a_ratio,
            )
        if v_ratio > 1.0 + tolerance:
            return LimitCheck(
                False, f"velocity reaches {v_ratio:.4f} x its limit", v_ratio, a_ratio
            )
        if a_ratio > 1.0 + tolerance:
            return LimitCheck(
                False, f"acceleration reaches {a_ratio:.4f} x its limit", v_ratio, a_ratio
            )
        return LimitCheck(True, "within limits", v_ratio, a_ratio)


def _u_bounds(
    tangent: np.ndarray, curvature: np.ndarray, x: float, amax: np.ndarray
) -> tuple[float, float]:
    """Interval of path accelerations u with |q' u + q'' x| <= a for every joint (may be empty
    when lo > hi; the speed ceiling keeps u = 0 inside it). The plain form of what
    ``_u_bound_lines`` precomputes for the passes (the tests compare the two)."""
    b = curvature * x
    moving = np.abs(tangent) > 1e-12
    c = tangent[moving]
    lo_j = (-amax[moving] - b[moving]) / c
    hi_j = (amax[moving] - b[moving]) / c
    lo = np.minimum(lo_j, hi_j)
    hi = np.maximum(lo_j, hi_j)
    return (float(lo.max()), float(hi.min())) if len(c) else (-np.inf, np.inf)


def _u_bound_lines(
    tangent: np.ndarray, curvature: np.ndarray, amax: np.ndarray
) -> list[list[tuple[float, float]]]:
    """``_u_bounds`` as lines in x, per waypoint: lo(x) = max_j (alpha_j + beta_j x) and
    hi(x) = min_j (-alpha_j + beta_j x), alpha_j = -a_j / |q'_j|, beta_j = -q''_j / q'_j
    (joints with q'_j = 0 left out). Python lists of (alpha, beta) pairs, one list per waypoint,
    so the passes' scalar loop runs without numpy's per-call overhead."""
    moving = np.abs(tangent) > 1e-12
    safe = np.where(moving, tangent, 1.0)  # the rows' still joints are dropped below
    alpha, beta = -amax / np.abs(safe), -curvature / safe
    return [
        [(a, b) for a, b, m in zip(a_row, b_row, m_row) if m]
        for a_row, b_row, m_row in zip(alpha.tolist(), beta.tolist(), moving.tolist())
    ]


def _profile(
    ds: np.ndarray, x_max: np.ndarray, lines: list[list[tuple[float, float]]]
) -> np.ndarray:
    """Backward then forward pass: x = sdot^2 at each waypoint, shape (k,); ``lines`` from
    ``_u_bound_lines``."""
    m = len(ds)
    ds2 = (2.0 * ds).tolist()
    cap = x_max.tolist()
    xb = [0.0] * (m + 1)
    for i in range(m - 1, -1, -1):
        x_next, row = xb[i + 1], lines[i + 1]
        lo = max([a + b * x_next for a, b in row]) if row else -np.inf
        xb[i] = min(cap[i], x_next - ds2[i] * min(lo, 0.0))
    x = [0.0] * (m + 1)
    for i in range(m):
        x_i, row = x[i], lines[i]
        hi = min([-a + b * x_i for a, b in row]) if row else np.inf
        x[i + 1] = max(0.0, min(xb[i + 1], x_i + ds2[i] * max(hi, 0.0)))
    return np.array(x)


def time_parameterize(
    path: np.ndarray,
    velocity_limits_rad_s: np.ndarray,
    acceleration_limits_rad_s2: np.ndarray,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    joint_names: tuple[str, ...] = (),
    max_refinements: int = 10,
) -> TimedTrajectory:
    """Time a waypoint path within the scaled limits (see the module docstring).

    Args:
        path: waypoints, shape (k, nq), radians; consecutive duplicates are dropped, and a
            single segment gets its midpoint (a rest-to-rest motion needs an interior sample).
        velocity_limits_rad_s: shape (nq,), positive.
        acceleration_limits_rad_s2: shape (nq,), positive.
        velocity_scaling: factor in (0, 1] on the velocity limits (default 1: the full limits).
        acceleration_scaling: factor in (0, 1] on the acceleration limits.
        joint_names: stored on the result.
        max_refinements: rounds of lowering the speed ceiling where finite differences exceed a
            limit, before the uniform-scaling fallback.

    Returns:
        A ``TimedTrajectory`` whose ``check_limits()`` passes. Raises ValueError on bad input.
    """
    q = np.asarray(path, dtype=float)
    if q.ndim != 2 or len(q) == 0:
        raise ValueError(f"path must have shape (k, nq) with k >= 1, got {q.shape}")
    nq = q.shape[1]
    vmax = np.asarray(velocity_limits_rad_s, dtype=float).reshape(-1)
    amax = np.asarray(acceleration_limits_rad_s2, dtype=float).reshape(-1)
    if vmax.shape != (nq,) or amax.shape != (nq,):
        raise ValueError(f"limits must have shape ({nq},), got {vmax.shape} and {amax.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(vmax)) and np.all(np.isfinite(amax))):
        raise ValueError("path and limits must be finite")
    if np.any(vmax <= 0.0) or np.any(amax <= 0.0):
        raise ValueError("velocity and acceleration limits must be positive")
    for name, s in (
        ("velocity_scaling", velocity_scaling),
        ("acceleration_scaling", acceleration_scaling),
    ):
        if not (np.isfinite(s) and 0.0 < s <= 1.0):
            raise ValueError(f"{name} must be in (0, 1], got {s}")
    vmax, amax = vmax * velocity_scaling, amax * acceleration_scaling

    q = distinct_waypoints(q)
    if len(q) == 1:
        zeros = np.zeros((1, nq))
        return TimedTrajectory(np.zeros(1), q, zeros, zeros.copy(), vmax, amax, tuple(joint_names))
    if len(q) == 2:
        q = np.vstack([q[0], 0.5 * (q[0] + q[1]), q[1]])

    steps = np.diff(q, axis=0)  # (m, nq), m = k - 1
    ds = np.linalg.norm(steps, axis=1)  # arc length per segment
    d = steps / ds[:, None]  # unit segment directions
    k = len(q)
    tangent = np.empty((k, nq))
    curvature = np.zeros((k, nq))
    tangent[0], tangent[-1] = d[0], d[-1]
    span = (ds[:-1] + ds[1:])[:, None]
    tangent[1:-1] = (q[2:] - q[:-2]) / span  # 1. central differences in s
    curvature[1:-1] = 2.0 * (d[1:] - d[:-1]) / span
    speed_dir = np.abs(tangent)  # 2. speed ceiling
    speed_dir[1:] = np.maximum(speed_dir[1:], np.abs(d))
    speed_dir[:-1] = np.maximum(speed_dir[:-1], np.abs(d))
    with np.errstate(divide="ignore"):
        x_max = np.minimum(
            np.min((vmax / speed_dir) ** 2, axis=1), np.min(amax / np.abs(curvature), axis=1)
        )
    x_max[0] = x_max[-1] = 0.0

    lines = _u_bound_lines(tangent, curvature, amax)
    for _ in range(max_refinements + 1):  # 3.-4. passes and refinement
        x = _profile(ds, x_max, lines)
        sdot = np.sqrt(x)
        dt = 2.0 * ds / (sdot[:-1] + sdot[1:])
        w = steps / dt[:, None]
        ratio = np.max(np.abs(_waypoint_accelerations(w, dt)) / amax, axis=1)
        if ratio.max() <= 1.0:
            break
        over = ratio > 1.0
        x_max[over] = np.minimum(x_max[over], x[over]) / ratio[over]
    worst = float(ratio.max())
    if worst > 1.0:  # 5. fallback: uniform scaling
        dt = dt * np.sqrt(worst) * (1.0 + 1e-9)
        w = steps / dt[:, None]
    times = np.concatenate([[0.0], np.cumsum(dt)])
    dt = np.diff(times)  # what check_limits will recompute from the times
    w = steps / dt[:, None]
    return TimedTrajectory(
        times,
        q,
        _waypoint_velocities(w, dt),
        _waypoint_accelerations(w, dt),
        vmax,
        amax,
        tuple(joint_names),
    )
