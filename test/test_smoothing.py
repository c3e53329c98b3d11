"""Trajectories a controller accepts: resampled at 1 kHz, the returned trajectory keeps positions,
velocities, accelerations and jerks within the Franka Panda's published limits, its acceleration
is continuous (no step larger than the jerk limit allows in 1 ms), it starts and ends at rest,
and its samples stay on the manifold and collision-free (at the resolution the planner verifies
a path with: configurations 0.05 rad apart)."""

from pathlib import Path

import numpy as np
import pytest

from lpo_planner.planning import make_planner
from lpo_planner.planning.smoothing import _spaced, peaks, sample
from lpo_planner.planning.timing import time_parameterize
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.scenarios.problems import load_problem

CASES = [
    ("panda_orientation", 3),
    ("panda_orientation", 1),
    ("panda_dual", 1),
    ("panda_dual", 5),
    ("panda_dual_orientation", 1),
    ("panda_dual_orientation", 6),
]
"""Problems of each scenario, among them paths that start on a joint limit or graze a box."""


@pytest.mark.parametrize(("name", "index"), CASES)
def test_a_planned_trajectory_is_jerk_limited_at_1_khz(name, index):
    s = load_scenario(name)
    p = load_problem(s, index)
    planner = make_planner("cbirrt2", s, p.scene.boxes)
    result = planner.plan(p.start, p.goal, p.condition, time_limit_s=20.0, seed=0)
    assert result.success, result.message
    tr = result.trajectory
    assert tr.jerk_limits_rad_s3 is not None and "jerk-limited" in result.message
    assert tr.check_limits()
    times, q, v, a, j = sample(tr, 1e-3)
    robot = s.robot
    assert np.all(q >= robot.lower_rad - 1e-9) and np.all(q <= robot.upper_rad + 1e-9)
    assert np.all(np.abs(v) <= robot.velocity_limit_rad_s * (1 + 1e-6))
    assert np.all(np.abs(a) <= robot.acceleration_limit_rad_s2 * (1 + 1e-6))
    assert np.all(np.abs(j) <= robot.jerk_limit_rad_s3 * (1 + 1e-6))
    # continuous acceleration: no 1 ms step beyond what the jerk limit allows
    steps = np.abs(np.diff(a, axis=0)) / np.diff(times)[:, None]
    assert np.all(steps <= robot.jerk_limit_rad_s3 * (1 + 1e-3))
    assert np.allclose(v[[0, -1]], 0.0) and np.allclose(a[[0, -1]], 0.0)
    assert np.allclose(q[0], p.start) and np.allclose(q[-1], p.goal, atol=1e-9)
    # the knots are the trajectory's points, and the samples stay valid
    knots = sample(tr, 1e9)  # only the two ends
    assert np.allclose(knots[1][[0, -1]], tr.positions[[0, -1]])
    checker = planner.checker_for(p.condition)
    assert max(s.constraint.residual(x, p.condition) for x in q[::10]) <= 1e-3
    # collision-free at the planner's verification resolution (samples 0.05 rad apart)
    spaced = q[_spaced(q, planner.options.delta_rad)]
    assert all(checker.is_valid(x) for x in spaced)


def test_the_peaks_bound_the_samples_of_a_quintic():
    s = load_scenario("panda_orientation")
    p = load_problem(s, 3)
    r = make_planner("cbirrt2", s, p.scene.boxes).plan(p.start, p.goal, p.condition, seed=0)
    tr = r.trajectory
    _, _, v, a, j = sample(tr, 2e-5)
    pv, pa, pj = peaks(tr)
    # acceleration and jerk peaks are exact; velocity's come from 16 samples per segment, within
    # the 0.1 % the stretch keeps in hand (smoothing.SLACK)
    for sampled, peak, slack in ((v, pv, 1e-3), (a, pa, 1e-6), (j, pj, 1e-6)):
        top = np.max(np.abs(sampled), axis=0)
        assert np.all(top <= peak * (1 + slack) + 1e-12)
        assert np.all(top >= 0.95 * peak)  # and nearly attained


def test_the_finite_difference_timing_is_not_jerk_limited():
    """The plain time parameterisation (its accelerations step at the waypoints) carries no
    jerk limits, so its own model is checked."""
    s = load_scenario("panda_orientation")
    p = load_problem(s, 3)
    tr = time_parameterize(
        np.stack([p.start, 0.5 * (p.start + p.goal), p.goal]),
        s.robot.velocity_limit_rad_s,
        s.robot.acceleration_limit_rad_s2,
    )
    assert tr.jerk_limits_rad_s3 is None and tr.check_limits()


def test_where_the_repair_cannot_converge_the_trajectory_stops_at_every_waypoint():
    """A verify that refuses every smooth sample off the waypoints: ``smooth`` gives up its
    repair and returns the stop-and-go trajectory, which runs along the straight segments
    between the waypoints and keeps every limit."""
    from lpo_planner.planning.smoothing import smooth

    s = load_scenario("panda_dual")
    p = load_problem(s, 1)
    result = make_planner("cbirrt2", s, p.scene.boxes, jerk_limited=False).plan(
        p.start, p.goal, p.condition, time_limit_s=20.0, seed=0
    )
    assert result.success, result.message
    timed = result.trajectory
    waypoints = timed.positions

    def on_a_segment(q: np.ndarray) -> bool:
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            d = b - a
            t = np.clip(np.dot(q - a, d) / max(np.dot(d, d), 1e-18), 0.0, 1.0)
            if np.linalg.norm(a + t * d - q) < 1e-9:
                return True
        return False

    def refuse_off_segment(samples: np.ndarray) -> int | None:
        return next((k for k, q in enumerate(samples) if not on_a_segment(q)), None)

    robot = s.robot
    out = smooth(
        timed, robot.jerk_limit_rad_s3, refuse_off_segment, robot.lower_rad, robot.upper_rad
    )
    assert out.trajectory is not None and "a stop at every waypoint" in out.message
    times, q, v, a, j = sample(out.trajectory, 1e-3)
    assert np.all(np.abs(v) <= robot.velocity_limit_rad_s * (1 + 1e-6))
    assert np.all(np.abs(a) <= robot.acceleration_limit_rad_s2 * (1 + 1e-6))
    assert np.all(np.abs(j) <= robot.jerk_limit_rad_s3 * (1 + 1e-6))
    assert np.allclose(out.trajectory.velocities, 0.0)
    assert refuse_off_segment(q[:: max(1, len(q) // 400)]) is None


def _walk(n: int, nq: int, seed: int) -> np.ndarray:
    """A waypoint path of n steps of 0.01-0.05 rad per joint, shape (n + 1, nq)."""
    rng = np.random.default_rng(seed)
    steps = rng.uniform(0.01, 0.05, (n, nq)) * rng.choice([-1.0, 1.0], (n, nq))
    return np.vstack([np.zeros(nq), np.cumsum(steps, axis=0)])


def test_a_planned_path_with_a_waypoint_a_rounding_error_from_the_next_is_timed_within_limits():
    """A UR5 path as LCBiRRT-LPO verified it (problem 0), with two waypoints 3e-16 rad apart:
    timed as distinct points, their duration vanished in the sum of the times and the
    acceleration reached 1.08 x its limit."""
    robot = load_scenario("ur5_orientation").robot
    path = np.load(Path(__file__).parent / "data" / "ur5_path_near_duplicate.npy")
    assert np.min(np.max(np.abs(np.diff(path, axis=0)), axis=1)) < 1e-15
    timed = time_parameterize(path, robot.velocity_limit_rad_s, robot.acceleration_limit_rad_s2)
    assert timed.check_limits(), timed.check_limits().reason
    assert np.array_equal(timed.positions[-1], path[-1])


def test_a_waypoint_a_rounding_error_from_the_last_is_one_point_of_the_trajectory():
    """The timing treats waypoints closer than a rounding error as one point, and the goal
    stays exactly the path's last waypoint."""
    robot = load_scenario("ur5_orientation").robot
    path = _walk(400, robot.nq, seed=3)
    along = path[200] - path[199]  # a step along the path, as a projection leaves it
    path = np.insert(path, 200, path[199] + 1e-14 * along, axis=0)
    path = np.vstack([path, path[-1] + 1e-14 * (path[-1] - path[-2])])
    timed = time_parameterize(path, robot.velocity_limit_rad_s, robot.acceleration_limit_rad_s2)
    assert timed.check_limits(), timed.check_limits().reason
    assert np.all(np.diff(timed.times_s) > 0.0)
    assert len(timed.positions) == len(path) - 2
    assert np.array_equal(timed.positions[-1], path[-1])


def test_stopping_at_every_waypoint_times_each_segment_on_its_own():
    """A very short segment among long ones slows only itself: the stop-and-go trajectory is
    barely longer than that of the same path without the short segment."""
    from lpo_planner.planning.smoothing import _stop_and_go

    robot = load_scenario("panda_orientation").robot
    path = _walk(30, robot.nq, seed=4)
    with_short = np.insert(path, 15, path[14] + 1e-5, axis=0)
    durations = []
    for p in (path, with_short):
        timed = time_parameterize(p, robot.velocity_limit_rad_s, robot.acceleration_limit_rad_s2)
        out = _stop_and_go(timed, robot.jerk_limit_rad_s3, "a test")
        _, q, v, a, j = sample(out.trajectory, 1e-3)
        assert np.all(np.abs(v) <= robot.velocity_limit_rad_s * (1 + 1e-6))
        assert np.all(np.abs(a) <= robot.acceleration_limit_rad_s2 * (1 + 1e-6))
        assert np.all(np.abs(j) <= robot.jerk_limit_rad_s3 * (1 + 1e-6))
        assert np.allclose(out.trajectory.positions, timed.positions)
        durations.append(out.trajectory.times_s[-1])
    assert durations[1] < 1.05 * durations[0]
