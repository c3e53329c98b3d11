"""The committed benchmark problems and the scene/problem generator behind them."""

import numpy as np
import pytest

from lpo_planner.scenarios.definitions import SCENARIO_NAMES, load_scenario
from lpo_planner.scenarios.problems import (
    BENCHMARK_SEED_BASE,
    PORTABLE_REGENERATION,
    REGENERATION_ATOL_RAD,
    load_problem,
    load_problem_set,
    problem_set_path,
)
from lpo_planner.scenarios.scenes import direct_geodesic, make_problem


@pytest.fixture(scope="module", params=SCENARIO_NAMES)
def scenario(request):
    return load_scenario(request.param)


def test_problem_set_is_small_and_complete(scenario):
    path = problem_set_path(scenario.name)
    assert path.stat().st_size < 200_000
    ps = load_problem_set(scenario.name)
    assert len(ps) == 100
    assert np.all(ps.seeds >= BENCHMARK_SEED_BASE)  # training scenes use seeds below this
    assert len(set(ps.seeds.tolist())) == 100


def test_every_committed_problem_is_on_the_manifold_and_collision_free(scenario):
    ps = load_problem_set(scenario.name)
    con = scenario.constraint
    for k in range(len(ps)):
        c = ps.conditions[k]
        con.check_condition(c)
        checker = scenario.collision_checker(
            c, [b for b in load_problem(scenario, k, ps).scene.boxes]
        )
        for q in (ps.starts[k], ps.goals[k]):
            assert np.linalg.norm(con.value(q, c)) <= 1e-4
            assert scenario.robot.within_limits(q)
            assert checker.is_valid(q), f"problem {k}: {checker.colliding_pairs(q)}"


def test_most_direct_paths_collide(scenario):
    ps = load_problem_set(scenario.name)
    rate = ps.direct_path_collides.mean()
    print(f"{scenario.name}: direct geodesic invalid in {rate:.0%} of the problems")
    assert rate >= 0.8


def test_dual_arm_tray_moves_between_tables(scenario):
    if not scenario.holds_tray:
        pytest.skip("single arm")
    from lpo_planner.kinematics.constraints import tray_placement

    ps = load_problem_set(scenario.name)
    for k in range(0, len(ps), 10):
        c = ps.conditions[k]
        for q, sign in ((ps.starts[k], 1), (ps.goals[k], -1)):
            tray = scenario.robot.frame_pose(q, scenario.robot.ee_frames[0]) * tray_placement(c)
            assert sign * tray.translation[1] > 0.44
            assert 0.64 < tray.translation[2] < 0.76
            assert tray.rotation[2, 2] > 1 - 1e-4  # level


def test_recomputed_direct_path_matches_the_stored_flag(scenario):
    """The flag is recomputed from the stored start, goal and boxes (the problem's identity)."""
    ps = load_problem_set(scenario.name)
    for k in (0, 1):
        p = load_problem(scenario, k, ps)
        checker = scenario.collision_checker(p.condition, p.scene.boxes)
        walk = direct_geodesic(scenario, checker, p.condition, p.start, p.goal)
        assert (not walk.valid) == ps.direct_path_collides[k], (k, walk.reason)


def test_portable_problems_regenerate_within_tolerance(scenario):
    """On any CPU, a single-arm problem regenerates from its seed to within REGENERATION_ATOL_RAD
    (not bit for bit: other CPUs round differently in the last bits)."""
    if scenario.name not in PORTABLE_REGENERATION:
        pytest.skip("dual-arm endpoints do not regenerate across CPUs (scene module docstring)")
    ps = load_problem_set(scenario.name)
    for k in range(10):
        if ps.replaced[k] >= 0:
            continue
        p = make_problem(scenario, int(ps.seeds[k]))
        np.testing.assert_allclose(p.condition, ps.conditions[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.start, ps.starts[k], rtol=0, atol=REGENERATION_ATOL_RAD)
        np.testing.assert_allclose(p.goal, ps.goals[k], rtol=0, atol=REGENERATION_ATOL_RAD)
        assert p.direct_path_collides == ps.direct_path_collides[k]


def test_scene_determinism(scenario):
    a, b, other = make_problem(scenario, 3), make_problem(scenario, 3), make_problem(scenario, 4)
    assert np.array_equal(a.scene.occupancy, b.scene.occupancy)
    assert a.scene.sdf.values_m.tobytes() == b.scene.sdf.values_m.tobytes()
    assert np.array_equal(a.start, b.start)
    assert not np.array_equal(a.scene.occupancy, other.scene.occupancy)


def test_bad_problem_requests():
    with pytest.raises(ValueError, match="unknown scenario"):
        problem_set_path("panda_triple")
    scenario = load_scenario("panda_orientation")
    with pytest.raises(ValueError, match="out of range"):
        load_problem(scenario, 100)
