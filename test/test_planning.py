"""Planners without a learned model: CBiRRT2 and the precomputed-graph baseline on committed
benchmark problems, with verification, shortcutting and time parameterisation.

Every returned path is re-verified here independently of ``planning.verify``: residuals are
recomputed, limits compared, and collisions checked by a fresh Coal checker (broad phase on
every waypoint, Pinocchio's exhaustive pair loop on a subsample).
"""

import time

import numpy as np
import pytest
from path_checks import independent_check

from lpo_planner.planning import (
    PLANNERS,
    PlanStatus,
    make_planner,
    path_length_rad,
    shortcut_path,
    time_parameterize,
    verify_path,
)
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.scenarios.problems import load_problem
from lpo_planner.scenarios.scenes import make_problem
from lpo_planner.world.geometry import Box

# Easy committed problems (CBiRRT2 solves each quickly with seed 0; the rates over problems 0-9
# are in the planners' report). Generous limits keep the test robust.
EASY = {"panda_orientation": (0, 3), "panda_dual": (0, 1), "panda_dual_orientation": (0,)}
TIME_LIMIT_S = 30.0


@pytest.fixture(scope="module")
def scenarios():
    return {name: load_scenario(name) for name in EASY}


@pytest.mark.parametrize("name,index", [(n, k) for n, ks in EASY.items() for k in ks])
def test_cbirrt2_solves_committed_problems(scenarios, name, index):
    scenario = scenarios[name]
    problem = load_problem(scenario, index)
    result = make_planner("cbirrt2", scenario, problem.scene.boxes).plan(
        problem.start, problem.goal, problem.condition, time_limit_s=TIME_LIMIT_S, seed=0
    )
    print(f"{name} problem {index}: {result.summary()}")
    assert result.success, result.message
    assert result.status is PlanStatus.SOLVED and result.planner == "cbirrt2"
    independent_check(scenario, problem, result.path)
    assert result.path_length_rad == pytest.approx(path_length_rad(result.path))
    assert result.path_length_rad <= result.raw_path_length_rad + 1e-9
    assert result.planning_time_s >= result.search_time_s + result.check_time_s - 1e-6
    assert len(result.tree_sizes) == 2 and min(result.tree_sizes) >= 1

    traj = result.trajectory
    assert traj is not None and traj.check_limits()
    t, q = traj.times_s, traj.positions
    assert t[0] == 0.0 and np.all(np.diff(t) > 0.0)
    assert np.array_equal(q[0], problem.start) and np.array_equal(q[-1], problem.goal)
    assert not traj.velocities[0].any() and not traj.velocities[-1].any()
    # recompute segment velocities and finite-difference accelerations here
    w = np.diff(q, axis=0) / np.diff(t)[:, None]
    vmax = scenario.robot.velocity_limit_rad_s
    amax = scenario.robot.acceleration_limit_rad_s2
    assert np.all(np.abs(w) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(traj.velocities) <= vmax * (1 + 1e-6))
    wp = np.vstack([np.zeros((1, len(vmax))), w, np.zeros((1, len(vmax)))])
    dtp = np.concatenate([[0.0], np.diff(t), [0.0]])
    acc = np.diff(wp, axis=0) / (0.5 * (dtp[:-1] + dtp[1:]))[:, None]
    assert np.all(np.abs(acc) <= amax * (1 + 1e-6))


@pytest.fixture(scope="module")
def orientation(scenarios):
    scenario = scenarios["panda_orientation"]
    return scenario, load_problem(scenario, 0)


def test_same_seed_gives_the_same_path(orientation):
    scenario, p = orientation
    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    a = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=7)
    b = make_planner("cbirrt2", scenario, p.scene.boxes).plan(
        p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=7
    )
    other = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=8)
    assert a.success and b.success and other.success
    assert np.array_equal(a.path, b.path) and a.tree_sizes == b.tree_sizes
    assert np.array_equal(a.trajectory.times_s, b.trajectory.times_s)
    assert not np.array_equal(a.path, other.path)


def test_plan_neither_seeds_nor_draws_from_the_global_generators(orientation):
    """The search draws only from its own generator (``np.random.default_rng(seed)``): numpy's
    and torch's global states are the same after a plan, and scrambling them between two plans
    with one seed does not change the path."""
    import torch

    scenario, p = orientation
    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    np.random.seed(123)
    torch.manual_seed(123)
    np_state, torch_state = np.random.get_state()[1].copy(), torch.get_rng_state().clone()
    a = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=7)
    assert np.array_equal(np.random.get_state()[1], np_state) and torch.equal(
        torch.get_rng_state(), torch_state
    )
    np.random.seed(999)
    torch.manual_seed(999)
    b = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=7)
    assert a.success and np.array_equal(a.path, b.path)


def test_time_limit_is_respected(scenarios):
    scenario = scenarios["panda_dual"]
    # seed 500002, panda_dual's original problem 2: CBiRRT2 and LCBiRRT-LPO did not solve it
    # in 60 s (it is replaced in the committed set, problem_sets/replacements.json)
    p = make_problem(scenario, 500_002)
    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    t0 = time.perf_counter()
    result = planner.plan(p.start, p.goal, p.condition, time_limit_s=0.2, seed=0)
    elapsed = time.perf_counter() - t0
    print(f"time limit 0.2 s: {result.status.value} after {elapsed:.3f} s")
    assert result.status is PlanStatus.TIMED_OUT and not result.success
    assert elapsed < 0.2 + 0.3
    assert result.path.shape == (0, scenario.robot.nq) and result.trajectory is None
    assert "0.2 s" in result.message


def test_invalid_endpoints_are_reported(orientation):
    scenario, p = orientation
    hand = scenario.robot.frame_pose(p.start, scenario.robot.ee_frames[0]).translation
    blocker = Box(center_m=tuple(hand), size_m=(0.05, 0.05, 0.05))
    planner = make_planner("cbirrt2", scenario, list(p.scene.boxes) + [blocker])
    r = planner.plan(p.start, p.goal, p.condition, time_limit_s=5.0)
    assert (
        r.status is PlanStatus.START_INVALID
        and "in collision" in r.message
        and "box_" in r.message
    )

    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    off = p.goal.copy()
    off[5] += 0.3  # wrist pitch tilts the cup
    r = planner.plan(p.start, off, p.condition, time_limit_s=5.0)
    assert r.status is PlanStatus.GOAL_INVALID and "violates the constraint" in r.message

    outside = p.start.copy()
    outside[3] = scenario.robot.upper_rad[3] + 0.1
    r = planner.plan(outside, p.goal, p.condition, time_limit_s=5.0)
    assert r.status is PlanStatus.START_INVALID and "joint limits" in r.message

    same = planner.plan(p.start, p.start, p.condition, time_limit_s=5.0)
    assert same.success and same.path_length_rad == 0.0 and same.trajectory.duration_s == 0.0

    with pytest.raises(ValueError, match="shape"):
        planner.plan(p.start[:5], p.goal, p.condition)
    with pytest.raises(ValueError, match="NaN"):
        planner.plan(np.full_like(p.start, np.nan), p.goal, p.condition)
    with pytest.raises(ValueError, match="time_limit_s"):
        planner.plan(p.start, p.goal, p.condition, time_limit_s=0.0)


def test_dual_arm_condition_is_checked(scenarios):
    scenario = scenarios["panda_dual"]
    p = load_problem(scenario, 0)
    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    with pytest.raises(ValueError, match="condition"):
        planner.plan(p.start, p.goal, None)
    with pytest.raises(ValueError, match="outside"):
        planner.plan(p.start, p.goal, [1.0, 0.05, 0.3])


def test_unknown_planner_and_option(orientation):
    scenario, p = orientation
    with pytest.raises(ValueError, match="known: .*cbirrt2"):
        make_planner("rrt_star", scenario, p.scene.boxes)
    with pytest.raises(ValueError, match="step_rad"):
        make_planner("cbirrt2", scenario, p.scene.boxes, steps=3)
    assert {"cbirrt2", "precomputed_graph"} <= set(PLANNERS)
    planner = make_planner("cbirrt2", scenario, p.scene.boxes, step_rad=0.3, shortcut_attempts=5)
    assert planner.options.step_rad == 0.3 and planner.options.shortcut_attempts == 5


def test_shortcut_never_lengthens_and_stays_valid(orientation):
    scenario, p = orientation
    planner = make_planner("cbirrt2", scenario, p.scene.boxes, shortcut_attempts=0)
    raw = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=1)
    assert raw.success and raw.shortcut_attempts == 0
    checker = planner.checker_for(p.condition)
    project_fn = planner.projection_for(p.condition)
    path = raw.path
    rng = np.random.default_rng(3)
    accepted = 0
    for _ in range(3):
        short = shortcut_path(checker, project_fn, path, rng, attempts=10)
        assert short.length_after_rad <= short.length_before_rad + 1e-12
        assert np.array_equal(short.path[0], p.start) and np.array_equal(short.path[-1], p.goal)
        # every waypoint valid (the walk's steps may exceed the dense bound until densified)
        fresh = scenario.collision_checker(p.condition, list(p.scene.boxes))
        assert all(
            fresh.is_valid(q) and np.linalg.norm(scenario.constraint.value(q, p.condition)) <= 1e-4
            for q in short.path
        )
        accepted += short.accepted
        path = short.path
    assert accepted > 0 and path_length_rad(path) < raw.path_length_rad
    dense = planner._densify_and_verify(path, p.start, p.goal, p.condition, checker, project_fn)
    assert not isinstance(dense, str), dense
    independent_check(scenario, p, dense)


def test_shortcut_chord_probes_only_skip_walks(orientation, monkeypatch):
    """Probing the chord never adds a walk: with probes, the same random pairs lead to at most
    as many geodesic walks, and the result is still valid and not longer."""
    from lpo_planner.planning import shortcut as shortcut_module

    scenario, p = orientation
    planner = make_planner("cbirrt2", scenario, p.scene.boxes, shortcut_attempts=0)
    raw = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=1)
    assert raw.success
    checker, project_fn = planner.checker_for(p.condition), planner.projection_for(p.condition)
    walks = []
    real_walk = shortcut_module.motion_valid
    monkeypatch.setattr(
        shortcut_module, "motion_valid", lambda *a, **k: walks.append(1) or real_walk(*a, **k)
    )
    counts = {}
    for probes in (0, 3):
        walks.clear()
        short = shortcut_path(
            checker, project_fn, raw.path, np.random.default_rng(5), attempts=30, probes=probes
        )
        counts[probes] = len(walks)
        assert short.length_after_rad <= short.length_before_rad + 1e-12
        fresh = scenario.collision_checker(p.condition, list(p.scene.boxes))
        assert all(fresh.is_valid(q) for q in short.path)
    assert counts[3] <= counts[0] and counts[0] > 0


def test_verify_path_rejects_bad_paths(orientation):
    scenario, p = orientation
    checker = scenario.collision_checker(p.condition, list(p.scene.boxes))
    ok = (
        make_planner("cbirrt2", scenario, p.scene.boxes)
        .plan(p.start, p.goal, p.condition, seed=0)
        .path
    )
    assert verify_path(scenario, checker, ok, p.start, p.goal, p.condition)
    jump = np.vstack([ok[:10], ok[20:]])
    r = verify_path(scenario, checker, jump, p.start, p.goal, p.condition)
    assert not r and "step 9" in r.reason and r.index == 9
    tilted = ok.copy()
    tilted[5, 5] += 0.02
    r = verify_path(scenario, checker, tilted, p.start, p.goal, p.condition)
    assert not r and r.index in (4, 5) and ("constraint" in r.reason or "step" in r.reason)
    r = verify_path(scenario, checker, ok[1:], p.start, p.goal, p.condition)
    assert not r and "start" in r.reason


def test_precomputed_graph_solves_and_reads_a_stored_set(orientation, tmp_path):
    scenario, p = orientation
    planner = make_planner("precomputed_graph", scenario, p.scene.boxes, graph_size=300)
    r = planner.plan(p.start, p.goal, p.condition, time_limit_s=TIME_LIMIT_S, seed=0)
    print(
        f"precomputed graph: {r.summary()} (setup {r.setup_time_s:.2f} s, {planner.graph_source})"
    )
    assert r.success, r.message
    independent_check(scenario, p, r.path)
    assert "generated" in planner.graph_source and r.setup_time_s > 0.0
    stored = tmp_path / "graph.npz"
    np.savez(
        stored,
        scenario=np.array(scenario.name),
        configurations=planner.graph,
        conditions=np.zeros((len(planner.graph), 0)),
    )
    again = make_planner("precomputed_graph", scenario, p.scene.boxes, graph_file=str(stored))
    again.prepare(p.condition)
    assert again.graph_source == f"{len(planner.graph)} stored configurations"
    assert np.array_equal(again.graph, planner.graph)


def test_time_parameterisation_limits_and_scaling():
    vmax = np.full(7, 2.0)
    amax = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])  # the Panda's, rad/s^2
    line = np.linspace(0.0, 1.0, 41)[:, None] * np.eye(7)[1]  # joint 2 alone, a = 7.5 rad/s^2
    traj = time_parameterize(line, vmax, amax)
    assert traj.check_limits()
    best = 1.0 / 2.0 + 2.0 / 7.5  # trapezoid: cruise at 2 rad/s
    assert best <= traj.duration_s <= 1.05 * best
    slow = time_parameterize(line, vmax, amax, velocity_scaling=0.5, acceleration_scaling=0.25)
    assert slow.check_limits() and slow.duration_s > 1.9 * traj.duration_s
    assert np.all(slow.velocity_limits_rad_s == 1.0)
    arc = np.stack([np.cos(np.linspace(0, np.pi, 80)), np.sin(np.linspace(0, np.pi, 80))], 1)
    curve = np.hstack([arc, np.zeros((80, 5))])
    assert time_parameterize(curve, vmax, amax).check_limits()
    assert time_parameterize(line[[0, -1]], vmax, amax).check_limits()  # a single segment
    single = time_parameterize(line[:1], vmax, amax)
    assert single.duration_s == 0.0 and single.check_limits()
    with pytest.raises(ValueError, match="velocity_scaling"):
        time_parameterize(line, vmax, amax, velocity_scaling=1.5)
    with pytest.raises(ValueError, match="positive"):
        time_parameterize(line, np.zeros(7), amax)


def test_time_parameterisation_passes_match_the_plain_u_bounds():
    """The passes' precomputed bound lines give the profile of the plain per-waypoint bounds."""
    from lpo_planner.planning import timing

    def plain_profile(ds, tangent, curvature, x_max, amax):
        m = len(ds)
        xb = np.zeros(m + 1)
        for i in range(m - 1, -1, -1):
            lo, _ = timing._u_bounds(tangent[i + 1], curvature[i + 1], xb[i + 1], amax)
            xb[i] = min(x_max[i], xb[i + 1] - 2.0 * ds[i] * min(lo, 0.0))
        x = np.zeros(m + 1)
        for i in range(m):
            _, hi = timing._u_bounds(tangent[i], curvature[i], x[i], amax)
            x[i + 1] = max(0.0, min(xb[i + 1], x[i] + 2.0 * ds[i] * max(hi, 0.0)))
        return x

    rng = np.random.default_rng(3)
    for nq in (7, 14):
        q = np.cumsum(rng.normal(0.0, 0.03, (120, nq)), axis=0)
        q[:, 2] = 0.0  # a joint that never moves (no bound line)
        steps = np.diff(q, axis=0)
        ds = np.linalg.norm(steps, axis=1)
        tangent = np.gradient(q, axis=0) / np.r_[ds, ds[-1]][:, None]
        curvature = rng.normal(0.0, 2.0, q.shape)
        x_max = rng.uniform(0.5, 5.0, len(q))
        x_max[[0, -1]] = 0.0
        amax = np.resize([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0], nq)
        fast = timing._profile(ds, x_max, timing._u_bound_lines(tangent, curvature, amax))
        assert np.allclose(
            fast, plain_profile(ds, tangent, curvature, x_max, amax), rtol=1e-12, atol=1e-12
        )
        assert fast[0] == 0.0 and fast[-1] == 0.0 and np.all(fast <= x_max + 1e-12)


def test_geodesic_waypoints_are_never_further_apart_than_verification_allows(scenarios):
    """Where a projection moves a step further than delta (rare at 0.05 rad, so delta is 0.3
    here), motion_valid checks projected midpoints too: what a search checked is exactly what
    the final verification re-checks."""
    from lpo_planner.planning.geodesic import max_step_for, motion_valid

    scenario = scenarios["panda_dual"]
    p = load_problem(scenario, 0)
    planner = make_planner("cbirrt2", scenario, p.scene.boxes)
    checker, project = planner.checker_for(p.condition), planner.projection_for(p.condition)
    rng = np.random.default_rng(3)
    walked, subdivided = 0, 0
    for _ in range(40):
        q, ok = project(p.start + rng.normal(0, 0.6, scenario.robot.nq))
        if not ok:
            continue
        w = motion_valid(checker, project, p.start, q, delta_rad=0.3).waypoints
        if len(w) > 2:
            walked += 1
            steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
            assert steps.max() <= max_step_for(0.3) + 1e-12
            subdivided += int((steps[:-1] < 0.27).any())  # a split step (regular ones are 0.3)
            assert all(checker.is_valid(x) for x in w)
    assert walked >= 10 and subdivided >= 1
