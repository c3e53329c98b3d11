"""Jerk-limited trajectories with continuous acceleration, from the time-optimal waypoint timing.

``time_parameterize`` bounds joint velocities and accelerations, but its accelerations jump at
the waypoints; Franka arms reject discontinuous acceleration. A ROS joint trajectory controller
given positions, velocities and accelerations at every point interpolates each segment with the
quintic polynomial that matches them at both ends (C2). ``smooth`` builds that piecewise quintic
through the timed waypoints and stretches time uniformly (t -> alpha t: velocities scale by
1 / alpha, accelerations by 1 / alpha^2, jerks by 1 / alpha^3) until velocity, acceleration and
jerk stay within their limits at every sample. Between waypoints the quintic leaves the verified
straight segments by a fraction of a millimetre, so the caller's ``verify`` checks the samples
again (constraint, collision, joint limits); where one fails, knots are added on the verified
segment there and the timing redone. Where that repair does not converge within its budget,
the trajectory stops at every waypoint, which keeps it on the verified segments.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lpo_planner.planning.timing import TimedTrajectory

SAMPLE_S = 1e-3
"""Sampling period of the limit checks, seconds (1 kHz, a controller's rate)."""
MAX_REFINEMENTS = 16
"""Rounds of repair where the smooth path fails the check: knots added on the verified segment
there, then, where that did not help, rest at that segment's ends."""
LIMIT_BAND_RAD = 1e-6
"""A joint this close to a limit at a waypoint counts as on it, radians."""
MAX_STRETCH = 20.0
"""Past this stretch of the durations the repair stops (its rounds grow the samples to verify
with the duration) and ``smooth`` stops at every waypoint instead."""
BUDGET_S = 0.5
"""Time the repair rounds may take per plan, seconds; then ``smooth`` stops at every
waypoint instead."""
SLACK = 1.001
"""Over-stretch, so that rounding does not leave a sample a hair above a limit."""
REST_PEAK_VELOCITY = 15.0 / 8.0
REST_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
REST_PEAK_JERK = 60.0
"""Peaks of the rest-to-rest quintic 10 tau^3 - 15 tau^4 + 6 tau^5 over a step d in time T, in
units of d / T, d / T^2 and d / T^3."""


@dataclass(frozen=True)
class SmoothingResult:
    """What ``smooth`` did.

    Attributes:
        trajectory: the jerk-limited trajectory (the waypoints, knots added where needed,
            stretched times and their velocities and accelerations), or None on failure.
        stretch: alpha, the factor on the input's durations (>= 1); with a stop at every
            waypoint, the factor on its total duration.
        message: what happened, for the plan's message.
    """

    trajectory: TimedTrajectory | None
    stretch: float
    message: str


def quintic_coefficients(trajectory: TimedTrajectory) -> np.ndarray:
    """Per segment, the quintic q(tau) = sum_i c_i tau^i on [0, dt] matching positions,
    velocities and accelerations at both ends: shape (k - 1, 6, nq)."""
    dt = np.diff(trajectory.times_s)[:, None]
    q, v, a = trajectory.positions, trajectory.velocities, trajectory.accelerations
    q0, q1, v0, v1, a0, a1 = q[:-1], q[1:], v[:-1], v[1:], a[:-1], a[1:]
    c3 = (20 * (q1 - q0) - (8 * v1 + 12 * v0) * dt - (3 * a0 - a1) * dt**2) / (2 * dt**3)
    c4 = (30 * (q0 - q1) + (14 * v1 + 16 * v0) * dt + (3 * a0 - 2 * a1) * dt**2) / (2 * dt**4)
    c5 = (12 * (q1 - q0) - 6 * (v1 + v0) * dt - (a0 - a1) * dt**2) / (2 * dt**5)
    return np.stack([q0, v0, a0 / 2, c3, c4, c5], axis=1)


def sample(
    trajectory: TimedTrajectory, period_s: float = SAMPLE_S, orders: int = 4
) -> tuple[np.ndarray, ...]:
    """The piecewise quintic at ``period_s`` (the end included): times (m,), then the first
    ``orders`` of positions, velocities, accelerations and jerks, (m, nq) each."""
    t = trajectory.times_s
    times = np.append(np.arange(0.0, t[-1], period_s), t[-1])
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    tau = (times - t[k])[:, None]
    c = quintic_coefficients(trajectory)[k]  # (m, 6, nq)
    out = []
    for order in range(orders):
        # the order-th derivative's coefficients, c_i (i + order)! / i!, by Horner's rule
        scale = [math.perm(i + order, order) for i in range(6 - order)]
        value = c[:, 5] * scale[-1]
        for i in range(4 - order, -1, -1):
            value = value * tau + c[:, i + order] * scale[i]
        out.append(value)
    return (times, *out)


def _stretched(
    trajectory: TimedTrajectory, alpha: float, jerk_limits_rad_s3: np.ndarray | None = None
) -> TimedTrajectory:
    return dataclasses.replace(
        trajectory,
        times_s=trajectory.times_s * alpha,
        velocities=trajectory.velocities / alpha,
        accelerations=trajectory.accelerations / alpha**2,
        jerk_limits_rad_s3=jerk_limits_rad_s3,
    )


def _refined(trajectory: TimedTrajectory, segments: np.ndarray) -> TimedTrajectory:
    """``trajectory`` with a knot in the middle of each of ``segments`` (indices): the chord's
    midpoint, reached halfway in time, with the mean velocity and acceleration of the segment's
    ends, so the quintic keeps closer to the verified straight segment there."""
    segments = np.unique(np.clip(segments, 0, len(trajectory.times_s) - 2))
    t = trajectory.times_s
    order = np.argsort(np.concatenate([t, 0.5 * (t[segments] + t[segments + 1])]), kind="stable")

    def with_mid(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x, 0.5 * (x[segments] + x[segments + 1])])[order]

    return dataclasses.replace(
        trajectory,
        times_s=with_mid(t),
        positions=with_mid(trajectory.positions),
        velocities=with_mid(trajectory.velocities),
        accelerations=with_mid(trajectory.accelerations),
    )


def peaks(trajectory: TimedTrajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The largest |velocity|, |acceleration| and |jerk| of the piecewise quintic per joint,
    shape (nq,) each: jerk and acceleration exactly (the jerk is quadratic in tau, so its and
    the acceleration's extrema are at the ends or at closed-form interior points), velocity
    from 16 samples per segment (short segments are sampled as finely as long ones)."""
    c = quintic_coefficients(trajectory)  # (s, 6, nq)
    dt = np.diff(trajectory.times_s)[:, None]  # (s, 1)
    c1, c2, c3, c4, c5 = (c[:, i] for i in range(1, 6))

    def jerk(tau):
        return 6 * c3 + 24 * c4 * tau + 60 * c5 * tau**2

    def acc(tau):
        return 2 * c2 + 6 * c3 * tau + 12 * c4 * tau**2 + 20 * c5 * tau**3

    def inside(tau):
        return np.where((tau > 0) & (tau < dt), tau, 0.0)

    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = inside(np.nan_to_num(-24 * c4 / (120 * c5)))  # jerk's extremum
        disc = (24 * c4) ** 2 - 4 * (60 * c5) * (6 * c3)  # jerk's roots: acceleration extrema
        root = np.sqrt(np.maximum(disc, 0.0))
        r1 = inside(np.nan_to_num((-24 * c4 + root) / (120 * c5)))
        r2 = inside(np.nan_to_num((-24 * c4 - root) / (120 * c5)))
    zero = np.zeros_like(dt)
    j_peak = np.max([np.abs(jerk(x)) for x in (zero, dt, vertex)], axis=0)
    a_peak = np.max([np.abs(acc(x)) for x in (zero, dt, r1, r2)], axis=0)
    taus = dt[:, :, None] * np.linspace(0.0, 1.0, 17)[None, None, :]  # (s, 1, 17)
    v = sum(i * c[:, i][:, :, None] * taus ** (i - 1) for i in range(1, 6))  # (s, nq, 17)
    return np.max(np.abs(v), axis=(0, 2)), a_peak.max(axis=0), j_peak.max(axis=0)


def stretch_for_limits(trajectory: TimedTrajectory, jerk_limits_rad_s3: np.ndarray) -> float:
    """The smallest uniform stretch alpha >= 1 that keeps the quintic's velocities,
    accelerations and jerks (``peaks``) within the limits: they scale as 1 / alpha,
    1 / alpha^2 and 1 / alpha^3."""
    v, a, j = peaks(trajectory)
    excess = max(
        float(np.max(v / trajectory.velocity_limits_rad_s)),
        float(np.sqrt(np.max(a / trajectory.acceleration_limits_rad_s2))),
        float(np.cbrt(np.max(j / np.asarray(jerk_limits_rad_s3, dtype=float)))),
    )
    return max(1.0, excess * SLACK)


def _spaced(q: np.ndarray, spacing_rad: float) -> np.ndarray:
    """Indices of samples (m, nq) at least ``spacing_rad`` apart (largest joint change from the
    last one kept), the first and last included. Each next index is found by one vectorised
    look over a window that doubles until it holds it."""
    keep, i, m = [0], 0, len(q)
    window = 64
    while i < m - 2:
        end = min(m - 1, i + 1 + window)
        far = np.max(np.abs(q[i + 1 : end] - q[i]), axis=1) >= spacing_rad
        if far.any():
            i += 1 + int(np.argmax(far))
            keep.append(i)
        elif end == m - 1:
            break
        else:
            window *= 2
    if keep[-1] != m - 1:
        keep.append(m - 1)
    return np.array(keep)


def _at_rest(trajectory: TimedTrajectory, mask: np.ndarray) -> TimedTrajectory:
    """``trajectory`` with zero velocity and acceleration where ``mask`` (k, nq) is true."""
    if not mask.any():
        return trajectory
    return dataclasses.replace(
        trajectory,
        velocities=np.where(mask, 0.0, trajectory.velocities),
        accelerations=np.where(mask, 0.0, trajectory.accelerations),
    )


def _knots(trajectory: TimedTrajectory, knots: np.ndarray) -> np.ndarray:
    """The (k, nq) mask of every joint at ``knots`` (indices, clipped to the trajectory): at rest
    there, the quintic between two such knots runs exactly along the straight, verified
    segment."""
    mask = np.zeros(trajectory.positions.shape, dtype=bool)
    mask[np.clip(knots, 0, len(trajectory.times_s) - 1)] = True
    return mask


def _on_limits(
    trajectory: TimedTrajectory, lower_rad: np.ndarray, upper_rad: np.ndarray
) -> np.ndarray:
    """The (k, nq) mask of joints on a limit at a waypoint (a path may run along a limit): at
    rest there, the quintic leaves the limit to third order, inwards, instead of overshooting."""
    q = trajectory.positions
    return (q <= lower_rad + LIMIT_BAND_RAD) | (q >= upper_rad - LIMIT_BAND_RAD)


def smooth(
    trajectory: TimedTrajectory,
    jerk_limits_rad_s3: np.ndarray,
    verify: Callable[[np.ndarray], int | None],
    lower_rad: np.ndarray | None = None,
    upper_rad: np.ndarray | None = None,
    verify_spacing_rad: float = 0.05,
    deadline_s: float = float("inf"),
) -> SmoothingResult:
    """A jerk-limited version of ``trajectory`` (see the module docstring).

    Args:
        trajectory: the time-optimal waypoint timing (its velocity and acceleration limits are
            kept).
        jerk_limits_rad_s3: shape (nq,), positive.
        verify: given sampled positions (m, nq), returns the index of the first one that fails
            (off the constraint manifold, in collision or outside the joint limits), or None.
        lower_rad, upper_rad: the joint limits, shape (nq,) (joints on them start and stop at
            rest there).
        verify_spacing_rad: the 1 kHz samples handed to ``verify`` are this far apart (largest
            joint change), the resolution at which the planner verified the waypoint path.
        deadline_s: ``time.perf_counter()`` after which no further repair round starts (the
            answer's time limit); the result is then None. Past ``BUDGET_S`` of repair, a
            stretch of ``MAX_STRETCH`` or ``MAX_REFINEMENTS`` rounds the trajectory stops at
            every waypoint instead (``_stop_and_go``).
    """
    budget_end = time.perf_counter() + BUDGET_S
    if len(trajectory.times_s) < 2:
        return SmoothingResult(trajectory, 1.0, "")
    ends = np.array([0, len(trajectory.times_s) - 1])
    base = _at_rest(trajectory, _knots(trajectory, ends))  # it starts and stops at rest
    failed: set[int] = set()
    if lower_rad is not None and upper_rad is not None:
        base = _at_rest(base, _on_limits(base, np.asarray(lower_rad), np.asarray(upper_rad)))
    for _ in range(MAX_REFINEMENTS + 1):
        if time.perf_counter() > deadline_s:
            return SmoothingResult(None, 1.0, "jerk limiting stopped at the time limit")
        if time.perf_counter() > budget_end:
            return _stop_and_go(trajectory, jerk_limits_rad_s3, f"{BUDGET_S:g} s of repair")
        alpha = stretch_for_limits(base, jerk_limits_rad_s3)
        if alpha > MAX_STRETCH:
            return _stop_and_go(trajectory, jerk_limits_rad_s3, f"a stretch of x{alpha:.1f}")
        candidate = _stretched(base, alpha, np.asarray(jerk_limits_rad_s3, dtype=float))
        times, q = sample(candidate, SAMPLE_S, orders=1)
        keep = _spaced(q, verify_spacing_rad)
        bad = verify(q[keep])
        bad = None if bad is None else int(keep[bad])
        if bad is None:
            added = len(base.times_s) - len(trajectory.times_s)  # knots, not waypoints
            extra = f", {added} knots added" if added else ""
            return SmoothingResult(
                candidate, alpha, f"jerk-limited (durations x{alpha:.2f}{extra})"
            )
        segment = int(np.searchsorted(candidate.times_s, times[bad], side="right")) - 1
        if segment in failed:  # knots did not help there: stop at the segment's ends
            base = _at_rest(base, _knots(base, np.arange(segment - 1, segment + 3)))
        else:
            failed.add(segment)
            base = _refined(base, np.arange(segment - 2, segment + 3))
    return _stop_and_go(trajectory, jerk_limits_rad_s3, f"{MAX_REFINEMENTS} repair rounds")


def _stop_and_go(
    trajectory: TimedTrajectory, jerk_limits_rad_s3: np.ndarray, after: str
) -> SmoothingResult:
    """Every joint at rest at every waypoint: each segment is then a rest-to-rest quintic along
    the straight, verified segment, so nothing needs checking again; slow, but jerk-limited
    wherever the repair of the smooth path did not succeed. Each segment gets its own shortest
    duration (a rest-to-rest quintic over a step d peaks at 15/8 d / T in velocity,
    10 / sqrt(3) d / T^2 in acceleration and 60 d / T^3 in jerk), not one stretch for all: a
    uniform stretch would give every segment the slowdown of the shortest one."""
    jerk = np.asarray(jerk_limits_rad_s3, dtype=float)
    step = np.abs(np.diff(trajectory.positions, axis=0))  # (s, nq)
    durations = SLACK * np.max(
        np.maximum.reduce(
            [
                REST_PEAK_VELOCITY * step / trajectory.velocity_limits_rad_s,
                np.sqrt(REST_PEAK_ACCELERATION * step / trajectory.acceleration_limits_rad_s2),
                np.cbrt(REST_PEAK_JERK * step / jerk),
            ]
        ),
        axis=1,
    )
    zeros = np.zeros_like(trajectory.positions)
    rest = dataclasses.replace(
        trajectory,
        times_s=np.concatenate([[0.0], np.cumsum(durations)]),
        velocities=zeros,
        accelerations=zeros.copy(),
        jerk_limits_rad_s3=jerk,
    )
    factor = float(rest.times_s[-1] / trajectory.times_s[-1])
    return SmoothingResult(
        rest,
        factor,
        f"jerk-limited with a stop at every waypoint (duration x{factor:.2f}), after {after}",
    )
