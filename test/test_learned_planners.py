"""The learned planners with the shipped panda_orientation models: LCBiRRT(-LPO) plans
committed problems, MoveNodeZ moves a colliding latent waypoint out of collision, and LPO
repairs a latent path that plain LCBiRRT must replan."""

import copy
import time
from pathlib import Path

import numpy as np
import pytest
from path_checks import independent_check

from lpo_planner.learned.bundle import load_models
from lpo_planner.planning import PlanStatus, densify, make_planner
from lpo_planner.planning.base import SearchContext
from lpo_planner.planning.lcbirrt import LatentTree
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.scenarios.problems import load_problem

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module")
def setup():
    scenario = load_scenario("panda_orientation")
    return scenario, load_models(MODELS / "panda_orientation", scenario)


def _planner(setup, k, name="lcbirrt_lpo"):
    scenario, models = setup
    problem = load_problem(scenario, k)
    planner = make_planner(
        name,
        scenario,
        problem.scene.boxes,
        models=models,
        occupancy=problem.scene.occupancy,
        sdf=problem.scene.sdf,
    )
    return problem, planner


def _context(planner, problem):
    return SearchContext(
        problem.start,
        problem.goal,
        problem.condition,
        planner.checker_for(problem.condition),
        planner.projection_for(problem.condition),
        np.random.default_rng(0),
        time.perf_counter() + 60,
    )


def _straight_latent_chain(planner, problem, n):
    """A latent tree from the start: n nodes on the straight line to E(goal), the last the goal."""
    z_start, z_goal = planner._bound.encode(np.stack([problem.start, problem.goal]))
    tree, prev = LatentTree(z_start, problem.start), 0
    for a in np.linspace(0, 1, n + 1)[1:]:
        prev = tree.add(z_start + (z_goal - z_start) * a, prev)
    tree.q[prev] = problem.goal
    return tree, prev


@pytest.mark.parametrize("name", ["lcbirrt_lpo", "lcbirrt"])
def test_learned_planner_solves_a_committed_problem(setup, name):
    scenario, _ = setup
    problem, planner = _planner(setup, 3, name)
    result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)
    assert result.trajectory is not None and np.all(np.diff(result.trajectory.times_s) > 0)


def test_the_ur5_models_guide_lcbirrt_lpo_to_a_verified_path():
    """The second robot's shipped models (a UR5 holding a cup upright): LCBiRRT-LPO solves a
    committed problem and the path passes the independent check (constraint, limits, Coal)."""
    scenario = load_scenario("ur5_orientation")
    models = load_models(MODELS / "ur5_orientation", scenario)
    problem, planner = _planner((scenario, models), 2)
    result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)
    assert result.trajectory is not None and result.trajectory.check_limits()


def test_move_node_z_moves_a_colliding_waypoint_out_of_collision(setup):
    scenario, _ = setup
    problem, planner = _planner(setup, 0)
    planner.prepare(problem.condition)
    ctx = _context(planner, problem)
    tree, _ = _straight_latent_chain(planner, problem, 4)
    z = tree.z[1]
    fresh = scenario.collision_checker(problem.condition, list(problem.scene.boxes))
    q_before, ok = ctx.project(planner._bound.decode(z)[0])
    assert ok and not fresh.is_valid(q_before)  # the fixed case: the waypoint collides as it is
    q_moved, z_moved = planner._move_node_z(z, ctx)
    assert q_moved is not None and fresh.is_valid(q_moved)
    assert np.linalg.norm(scenario.constraint.value(q_moved, problem.condition)) <= 1e-4
    assert ctx.stats.moves_succeeded == 1 and not np.allclose(z_moved, z)


def test_moves_and_repairs_stop_at_the_time_limit(setup):
    """The MoveNodeZ case above and an LPO repair of start -> goal, with the time limit already
    passed: neither runs a single step (a failed plan could otherwise overrun its limit by the
    length of one repair, up to 0.3 s in the benchmarks), and the tree is left as it was."""
    problem, planner = _planner(setup, 0)
    planner.prepare(problem.condition)
    tree, end = _straight_latent_chain(planner, problem, 4)
    late = _context(planner, problem)
    late.deadline_s = time.perf_counter() - 1.0
    q_moved, z_moved = planner._move_node_z(tree.z[1], late)
    assert (
        q_moved is None and np.array_equal(z_moved, tree.z[1]) and late.stats.moves_succeeded == 0
    )
    nodes, parent = tree.n, tree.parent[end]
    assert not planner._repair_edge(tree, 0, end, late)
    assert tree.n == nodes and tree.parent[end] == parent and late.stats.moved_waypoints == 1
    assert (
        planner._move_node_z(tree.z[1], _context(planner, problem))[0] is not None
    )  # in time it moves


def test_lpo_repairs_a_path_that_plain_lcbirrt_replans(setup):
    """A fixed case for the shipped models: problem 26, six latent waypoints on the straight
    line from E(start) to E(goal). New models need a new case: try problems and chain lengths
    until the plain check fails and the LPO check succeeds."""
    scenario, _ = setup
    problem, planner = _planner(setup, 26)
    planner.prepare(problem.condition)
    tree, end = _straight_latent_chain(planner, problem, 6)
    plain_tree = copy.deepcopy(tree)
    plain = _context(planner, problem)
    assert (
        planner._check_path(plain_tree, end, False, plain) is not None
    )  # plain check deletes a branch
    lpo = _context(planner, problem)
    assert planner._check_path(tree, end, True, lpo) is None  # LPO repairs the whole path
    assert lpo.stats.moves_succeeded > 0
    path = tree.q[tree.path_to(end)]
    dense = densify(lpo.project, path, planner.options.delta_rad, planner.options.lam)
    assert dense
    independent_check(scenario, problem, dense.path)


def test_a_boxed_in_tree_grows_by_checked_configuration_steps(setup):
    """Problem 15 starts under the shelf: without help the start tree stays at one node while
    the goal tree grows. The stuck tree is found and grown by ConstrainedExtendQ; every
    node it gains is exactly valid and on the manifold."""
    scenario, _ = setup
    problem, planner = _planner(setup, 15)
    planner.prepare(problem.condition)
    z_start, z_goal = planner._bound.encode(np.stack([problem.start, problem.goal]))
    t_start, t_goal = LatentTree(z_start, problem.start), LatentTree(z_goal, problem.goal)
    for _ in range(20):
        t_goal.add(z_goal, 0)
    assert (
        planner._stuck_tree(t_start, t_goal) is t_start
        and planner._stuck_tree(t_goal, t_start) is t_start
    )
    assert planner.options.stuck_ratio > 0
    balanced = LatentTree(z_goal, problem.goal)
    for _ in range(2):
        balanced.add(z_goal, 0)
    assert planner.options.stuck_ratio == 3
    assert planner._stuck_tree(t_start, balanced) is None  # 1 node against 3: not under 1 / 3
    ctx = _context(planner, problem)
    fresh = scenario.collision_checker(problem.condition, list(problem.scene.boxes))
    step = planner.options.q_step_rad
    for extend in (planner._random_extend_q, planner._local_extend_q):
        tree = LatentTree(z_start, problem.start)
        for _ in range(30):
            extend(tree, ctx.rng, ctx)
        assert tree.size > 1, extend.__name__
        for i in range(1, tree.n):
            q, q_parent = tree.q[i], tree.q[tree.parent[i]]
            assert (
                fresh.is_valid(q)
                and np.linalg.norm(scenario.constraint.value(q, problem.condition)) <= 1e-4
            )
            assert tree.edges[i] is not None  # its incoming edge was checked
            assert (
                np.linalg.norm(q - q_parent) <= 1.1 * step
            )  # one ConstrainedExtendQ step (then projected)
    off = make_planner(
        "lcbirrt_lpo",
        scenario,
        problem.scene.boxes,
        models=setup[1],
        stuck_ratio=0.0,
        occupancy=problem.scene.occupancy,
        sdf=problem.scene.sdf,
    )
    assert off._stuck_tree(t_start, t_goal) is None  # stuck_ratio 0: the paper's loop


@pytest.mark.parametrize(
    "scenario_name, index",
    [("panda_orientation", 8), ("panda_dual", 6), ("panda_dual_orientation", 7)],
)
@pytest.mark.parametrize("name", ["latent_sampling", "lcbirrt", "lcbirrt_lpo"])
def test_learned_planners_solve_an_obstructed_problem_of_every_scenario(
    scenario_name, index, name
):
    """Problems whose direct geodesic collides; the shipped models of each scenario."""
    from lpo_planner.planning.factory import planner_for_problem

    scenario = load_scenario(scenario_name)
    problem = load_problem(scenario, index)
    assert problem.direct_path_collides
    result = planner_for_problem(name, scenario, problem).plan(
        problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0
    )
    print(f"{scenario_name} {index}: {result.summary()}")
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)


@pytest.mark.parametrize(
    "scenario_name, index", [("panda_dual", 6), ("panda_dual_orientation", 7)]
)
def test_the_geometry_validity_head_plans_an_obstructed_dual_arm_problem(scenario_name, index):
    """The dual-arm models' second validity head (the scene as explicit geometry) plans in
    place of the default one, and the path passes the independent check."""
    from lpo_planner.planning.factory import planner_for_problem

    scenario = load_scenario(scenario_name)
    problem = load_problem(scenario, index)
    planner = planner_for_problem("lcbirrt_lpo", scenario, problem, validity_head="geometry")
    assert planner.models.validity.sphere_input > 0
    result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    print(f"{scenario_name} {index} geometry head: {result.summary()}")
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)
    with pytest.raises(ValueError, match="unknown validity head 'exact'"):
        planner_for_problem("lcbirrt_lpo", scenario, problem, validity_head="exact")
    with pytest.raises(ValueError, match="cbirrt2 has no networks"):
        planner_for_problem("cbirrt2", scenario, problem, validity_head="geometry")


@pytest.mark.parametrize("name", ["lcbirrt_lpo", "latent_sampling"])
def test_same_seed_same_path_on_one_planner_object(setup, name):
    """Nothing left from one query (sample buffers) changes the next."""
    problem, planner = _planner(setup, 8, name) if name != "latent_sampling" else _latent(setup, 8)
    runs = [
        planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=s)
        for s in (5, 5, 6)
    ]
    assert all(r.success for r in runs), [r.message for r in runs]
    assert np.array_equal(runs[0].path, runs[1].path) and runs[0].tree_sizes == runs[1].tree_sizes
    assert not np.array_equal(runs[0].path, runs[2].path)


def _latent(setup, k):
    scenario, models = setup
    problem = load_problem(scenario, k)
    return problem, make_planner("latent_sampling", scenario, problem.scene.boxes, models=models)


@pytest.mark.parametrize("name", ["lcbirrt", "lcbirrt_lpo"])
def test_trees_meeting_at_a_root_are_bridged_by_a_checked_edge(name):
    """panda_dual problem 19: the trees meet where one node is a root (the true start or goal)
    and the other the projected decode of the same z, 1.7 rad away; that bridge used to go
    unchecked and the path failed the final verification. Now it is checked."""
    from lpo_planner.planning.factory import planner_for_problem

    scenario = load_scenario("panda_dual")
    problem = load_problem(scenario, 19)
    result = planner_for_problem(name, scenario, problem).plan(
        problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0
    )
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)


def test_lcbirrt_options_reject_out_of_range_values():
    from lpo_planner.planning.lcbirrt import LCBiRRTOptions

    for bad, match in (
        (dict(stuck_local_rad=-0.1), "stuck_local_rad"),
        (dict(p_stuck_local=1.5), "p_stuck_local"),
        (dict(stuck_ratio=-1.0), "stuck_ratio"),
        (dict(interval=-1), "interval"),
        (dict(gamma=0.0), "gamma"),
        (dict(latent_step=1.0), "latent_step"),
        (dict(fallback_replans=-1), "fallback_replans"),
        (dict(fallback_replans=2.5), "fallback_replans"),
        (dict(rejection_radius=-0.1), "rejection_radius"),
    ):
        with pytest.raises(ValueError, match=match):
            LCBiRRTOptions(**bad)
    assert LCBiRRTOptions(stuck_local_rad=0.0).stuck_local_rad == 0.0  # 0: uniform targets only


def test_many_replans_hand_the_search_to_the_configuration_space_fallback(setup):
    """After fallback_replans rejected candidate paths the latent trees are dropped and CBiRRT2
    plans; the result says so and its path passes the same verification. 0 keeps the paper's
    loop."""
    scenario, _ = setup
    problem, planner = _planner(setup, 5)
    paper = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert (
        paper.success and paper.replans >= 1 and not paper.fallback
    )  # default 200: not reached here
    planner.options.fallback_replans = 1
    result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert result.status is PlanStatus.SOLVED, result.message
    assert result.fallback and "fallback (CBiRRT2) after 1 replans" in result.message
    assert result.replans == 1  # the fallback checks eagerly: no further replans
    independent_check(scenario, problem, result.path)
    planner.options.fallback_replans = 0
    again = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert not again.fallback and np.array_equal(
        again.path, paper.path
    )  # the default did not act on this run


def test_the_rejection_memory_traps_steps_near_a_refused_node(setup):
    """A node the exact check refused is remembered: a latent step within rejection_radius of
    it is Trapped without a network query, one farther off is not; a query starts with an
    empty memory, and planning with it still returns exactly verified paths."""
    from lpo_planner.planning.cbirrt2 import Extend
    from lpo_planner.planning.lcbirrt import LatentTree

    scenario, _ = setup
    problem, planner = _planner(setup, 3)
    planner.options.rejection_radius = 0.1
    planner.prepare(problem.condition)
    z0 = planner._bound.encode(problem.start[None])[0]
    tree = LatentTree(z0, problem.start)
    u0 = tree.u[0]
    direction = np.zeros_like(u0)
    direction[0] = 1.0 if u0[0] < 0.5 else -1.0
    target = u0 + 0.05 * direction  # within one latent_step (0.1): reached in one step
    planner._rejected = np.array([target + 0.02 * direction])
    assert planner._extend_z(tree, target)[0] is Extend.TRAPPED
    assert tree.size == 1  # nothing added

    def step(memory):
        planner._rejected = np.array(memory).reshape(-1, len(u0))
        return planner._extend_z(LatentTree(z0, problem.start), target)[0]

    assert step([target + 0.5 * direction]) is step([])  # a far refusal changes nothing
    planner.options.rejection_edges = True
    result = planner.plan(problem.start, problem.goal, problem.condition, time_limit_s=30, seed=0)
    assert result.status is PlanStatus.SOLVED, result.message
    independent_check(scenario, problem, result.path)
    assert len(planner._rejected) <= result.replans  # at most one refused node per replan
