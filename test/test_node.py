"""The ROS 2 node end to end: real rclpy, real DDS on loopback, the node in its own process.

Each module run uses its own ROS_DOMAIN_ID, loopback-only discovery and a private ROS_LOG_DIR;
every node process is stopped with SIGINT (SIGKILL after a timeout).
"""

import copy
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from path_checks import independent_check
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState, PointCloud2

from lpo_planner.planning.timing import TimedTrajectory
from lpo_planner.ros.client import NodeProcess, PlanClient
from lpo_planner.ros.conversions import joint_trajectory_to_arrays, numpy_to_voxel_grid
from lpo_planner.ros.demo import CONFIG
from lpo_planner.scenarios.definitions import load_scenario
from lpo_planner.scenarios.problems import load_problem
from lpo_planner.scenarios.scenes import make_problem
from lpo_planner.world.geometry import GridSpec
from lpo_planner.world.voxelize import voxelize_boxes
from lpo_planner_msgs.srv import PlanPath

R = PlanPath.Response
CASES = {  # scenario: (committed problem, planner the node uses by default for it)
    "panda_orientation": (3, "lcbirrt_lpo"),
    "panda_dual": (1, "cbirrt2"),
    "panda_dual_orientation": (1, "cbirrt2"),
    "ur5_orientation": (2, "cbirrt2"),
}
FINE = 4
"""Maps are published at 1/FINE of the model cell (the node resamples them for the networks)."""


def fine_map(scenario, problem):
    grid = GridSpec(scenario.grid.origin_m, scenario.grid.resolution_m / FINE, (32 * FINE,) * 3)
    return voxelize_boxes(list(scenario.fixed_boxes) + list(problem.scene.boxes), grid), grid


@pytest.fixture(scope="module")
def scenarios():
    return {name: load_scenario(name) for name in CASES}


@pytest.fixture(scope="module")
def node(ros, tmp_path_factory):
    proc = NodeProcess(ros, tmp_path_factory.mktemp("node") / "node.log").start()
    client = PlanClient()
    ready = client.wait_for_node(90)
    assert ready, proc.log()
    yield proc, client
    client.close()
    assert proc.stop() == 0, proc.log()


def _good(client, scenarios, name, **changes):
    s = scenarios[name]
    p = load_problem(s, CASES[name][0])
    args = dict(scenario=name, condition=p.condition, allowed_planning_time=20.0, seed=11)
    args.update(changes)
    return client.request(s.robot.joint_names, p.start, p.goal, **args), p


def _publish(client, scenarios, name, proc=None):
    """Publish the map of the scenario's test problem; with ``proc``, wait until the node has
    installed it. Returns (occupancy, grid, map sequence number or None)."""
    s = scenarios[name]
    occ, grid = fine_map(s, load_problem(s, CASES[name][0]))
    before = proc.log().count(" from VoxelGrid") if proc is not None else 0
    client.publish_map(occ, grid)
    if proc is None:
        return occ, grid, None
    assert _wait_for_map(proc, before + 1), proc.log()[-2000:]
    return occ, grid, before + 1


def _wait_for_map(proc, sequence, timeout_s=20.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if f"map {sequence} from" in proc.log():
            return True
        time.sleep(0.05)
    return False


def test_no_map_yet_is_refused(node, scenarios):
    proc, client = node
    req, _ = _good(client, scenarios, "panda_orientation")
    res = client.call(req)
    assert not res.success and res.error_code == R.COLLISION_CHECKING_UNAVAILABLE, res.message


@pytest.mark.parametrize("name", list(CASES))
def test_plans_every_scenario_and_publishes_the_trajectory(node, scenarios, name):
    proc, client = node
    before = len(client.trajectories)
    _publish(client, scenarios, name, proc)
    # the default scenario's request leaves the scenario field empty
    req, p = _good(client, scenarios, name, scenario="" if name == "panda_orientation" else name)
    t0 = time.perf_counter()
    res = client.call(req)
    round_trip = time.perf_counter() - t0
    assert res.success and res.error_code == R.SUCCESS, res.message
    assert res.scenario == name and res.planner == CASES[name][1] and res.seed == 11
    print(
        f"{name}: planning_time {res.planning_time:.3f} s (search {res.search_time:.3f}, check "
        f"{res.check_time:.3f}), round trip {round_trip:.3f} s, {res.num_waypoints} waypoints"
    )
    assert round_trip >= res.planning_time >= res.search_time
    assert res.left_map_volume == ("leaves the mapped volume" in res.message)
    s = scenarios[name]
    for traj in (res.trajectory,):
        names, t, q = joint_trajectory_to_arrays(traj)
        assert names == list(s.robot.joint_names) and traj.header.frame_id == "world"
        # stamp zero: a trajectory controller starts it on receipt
        assert (traj.header.stamp.sec, traj.header.stamp.nanosec) == (0, 0)
        assert t[0] == 0.0 and np.all(np.diff(t) > 0) and len(t) == res.num_waypoints
        independent_check(s, p, q)
        v = np.array([pt.velocities for pt in traj.points])
        assert np.all(np.abs(v) <= s.robot.velocity_limit_rad_s * (1 + 1e-6))
        # the points' quintic (what a trajectory controller interpolates) is jerk-limited
        acc = np.array([pt.accelerations for pt in traj.points])
        limits = (s.robot.velocity_limit_rad_s, s.robot.acceleration_limit_rad_s2)
        as_sent = TimedTrajectory(t, q, v, acc, *limits, (), s.robot.jerk_limit_rad_s3)
        assert as_sent.check_limits(tolerance=1e-5), as_sent.check_limits(tolerance=1e-5).reason
        assert res.path_length == pytest.approx(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())
    assert client.wait_for_trajectories(before + 1), "no trajectory on planned_trajectory"
    published = client.trajectories[-1]
    assert joint_trajectory_to_arrays(published)[2].tolist() == q.tolist()
    assert (published.header.stamp.sec, published.header.stamp.nanosec) == (0, 0)
    end = time.monotonic() + 10
    while (
        not (client.markers and _ee_points(client.markers[-1]) == len(q))
        and time.monotonic() < end
    ):
        client.spin_for(0.05)
    markers = client.markers[-1].markers
    arms = len(s.robot.ee_frames)
    assert [m.ns for m in markers[1 : 1 + arms]] == ["ee_path"] * arms
    assert {m.ns for m in markers[1 + arms :]} == {"held_object"} and len(markers) > 1 + arms
    # the end-effector path starts at the start configuration's hand position
    hand = s.robot.ee_poses(p.start)[0].translation
    first = markers[1].points[0]
    assert np.allclose([first.x, first.y, first.z], hand, atol=1e-9)


def _ee_points(marker_array):
    ee = [m for m in marker_array.markers if m.ns == "ee_path"]
    return len(ee[0].points) if ee else -1


def _bad_requests(client, scenarios):
    """(label, request, expected error code)."""
    s = scenarios["panda_orientation"]
    good, p = _good(client, scenarios, "panda_orientation")
    cases = []

    def case(label, code, **edit):
        req = copy.deepcopy(good)
        for field, value in edit.items():
            setattr(req, field, value)
        cases.append((label, req, code))
        return req

    case("unknown scenario", R.INVALID_GROUP_NAME, scenario="panda_tripod")
    case("unknown planner", R.INVALID_MOTION_PLAN_REQUEST, planner="rrt_star")
    case("negative lpo_interval", R.INVALID_MOTION_PLAN_REQUEST, lpo_interval=-3)
    case("negative planning time", R.INVALID_MOTION_PLAN_REQUEST, allowed_planning_time=-1.0)
    case("NaN planning time", R.INVALID_MOTION_PLAN_REQUEST, allowed_planning_time=float("nan"))
    case(
        "planning time above the maximum", R.INVALID_MOTION_PLAN_REQUEST, allowed_planning_time=1e5
    )
    case("condition of the wrong length", R.INVALID_GOAL_CONSTRAINTS, condition=[0.3])
    names, pos = list(s.robot.joint_names), list(p.start)

    def state(name_list, positions):
        return JointState(name=list(name_list), position=[float(v) for v in positions])

    case("missing joint", R.INVALID_ROBOT_STATE, start=state(names[:-1], pos[:-1]))
    case(
        "extra joint",
        R.INVALID_ROBOT_STATE,
        start=state(names + ["panda_finger_joint1"], pos + [0.01]),
    )
    case("duplicated joint", R.INVALID_ROBOT_STATE, start=state(names[:-1] + [names[0]], pos))
    case("name / position lengths differ", R.INVALID_ROBOT_STATE, goal=state(names, pos[:-2]))
    case(
        "NaN position",
        R.INVALID_ROBOT_STATE,
        goal=state(names, pos[:3] + [float("nan")] + pos[4:]),
    )
    case("infinite position", R.INVALID_ROBOT_STATE, start=state(names, [float("inf")] + pos[1:]))
    out = list(pos)
    out[3] = s.robot.lower_rad[3] - 0.2
    case(
        "outside the joint limits",
        R.START_STATE_VIOLATES_PATH_CONSTRAINTS,
        start=state(names, out),
    )
    tilted = list(pos)
    tilted[6] += 0.3  # the last joint turns the hand about its axis: the cup tilts
    tilted[5] += 0.3
    case("off the manifold (goal)", R.GOAL_VIOLATES_PATH_CONSTRAINTS, goal=state(names, tilted))
    in_shelf = None
    for k in range(60):  # a committed start of another scene that collides with this scene's map
        other = load_problem(s, k)
        checker = s.collision_checker(p.condition, list(p.scene.boxes))
        if not checker.is_valid(other.start):
            in_shelf = other.start
            break
    assert in_shelf is not None
    case("start in collision", R.START_STATE_IN_COLLISION, start=state(names, list(in_shelf)))
    case("goal in collision", R.GOAL_IN_COLLISION, goal=state(names, list(in_shelf)))
    # reordered names are fine: the good request with its start names reversed
    reordered = state(names[::-1], pos[::-1])
    return cases, good, reordered


def test_an_empty_start_is_the_robots_current_state_from_joint_states(node, scenarios):
    proc, client = node
    name = "panda_dual"
    _publish(client, scenarios, name, proc)
    req, p = _good(client, scenarios, name)
    s = scenarios[name]
    names = list(s.robot.joint_names)
    end = time.monotonic() + 10
    while client.joint_state_pub.get_subscription_count() == 0 and time.monotonic() < end:
        client.spin_for(0.05)
    # one message per arm, as two drivers would publish them
    for _ in range(10):  # a robot publishes its state continually; best effort may drop
        client.publish_joint_state(names[:7], p.start[:7])
        client.publish_joint_state(names[7:], p.start[7:])
        client.spin_for(0.05)
    req.start = JointState()
    res = client.call(req)
    assert res.success, res.message
    q = joint_trajectory_to_arrays(res.trajectory)[2]
    assert np.allclose(q[0], p.start, atol=1e-9)
    time.sleep(1.2)  # older than joint_state_timeout (1 s)
    res = client.call(req)
    assert res.error_code == R.INVALID_ROBOT_STATE and "s old" in res.message, res.message


def test_a_pose_goal_through_the_wire_ends_at_the_pose(node, scenarios):
    import pinocchio as pin

    from lpo_planner.kinematics.pose_goal import held_object_pose, pose_error

    proc, client = node
    name = "panda_orientation"
    _publish(client, scenarios, name, proc)
    req, p = _good(client, scenarios, name)
    s = scenarios[name]
    target = held_object_pose(s, p.goal, p.condition)
    quat = pin.Quaternion(target.rotation)
    req.goal = JointState()
    req.goal_pose.position.x, req.goal_pose.position.y, req.goal_pose.position.z = (
        float(v) for v in target.translation
    )
    o = req.goal_pose.orientation
    o.x, o.y, o.z, o.w = float(quat.x), float(quat.y), float(quat.z), float(quat.w)
    res = client.call(req)
    assert res.success, res.message
    final = joint_trajectory_to_arrays(res.trajectory)[2][-1]
    distance, angle = pose_error(target, held_object_pose(s, final, p.condition))
    assert distance <= 1e-3 and angle <= np.deg2rad(0.5)
    req.goal_pose.position.x = 3.0  # out of reach
    req.allowed_planning_time = 1.0
    res = client.call(req)
    assert res.error_code == R.NO_IK_SOLUTION and not res.success, res.message


def test_bad_requests_get_their_error_codes_and_the_node_keeps_serving(node, scenarios):
    proc, client = node
    _publish(client, scenarios, "panda_orientation", proc)
    cases, good, reordered = _bad_requests(client, scenarios)
    for label, req, code in cases:
        res = client.call(req)
        assert res.error_code == code and not res.success, (
            f"{label}: {res.error_code} {res.message}"
        )
        assert res.message and len(res.trajectory.points) == 0, label
        print(f"{label:35s} -> {res.error_code}: {res.message}")
    good.start = reordered
    res = client.call(good)
    assert res.success, res.message


def test_bad_maps_are_rejected_and_the_previous_map_kept(node, scenarios):
    proc, client = node
    occ, grid, sequence = _publish(client, scenarios, "panda_orientation", proc)
    good_msg = numpy_to_voxel_grid(occ, grid.origin_m, grid.resolution_m, "world")
    bad = []
    for label, edit in [
        ("resolution", lambda m: setattr(m, "resolution", 0.0)),
        ("resolution", lambda m: setattr(m, "resolution", -0.01)),
        ("entries", lambda m: setattr(m, "size_x", m.size_x - 1)),
        ("origin must be finite", lambda m: setattr(m.origin, "x", float("nan"))),
        (
            "exceeds the limit",
            lambda m: (setattr(m, "size_x", 2**20), setattr(m, "size_y", 2**20)),
        ),
        ("sizes must all be > 0", lambda m: setattr(m, "size_z", 0)),
        ("frame", lambda m: setattr(m.header, "frame_id", "camera_link")),
    ]:
        msg = copy.deepcopy(good_msg)
        edit(msg)
        client.map_pub.publish(msg)  # one at a time: the latched topic keeps only the newest
        bad.append(label)
        end = time.monotonic() + 20
        while proc.log().count("rejected VoxelGrid") < len(bad) and time.monotonic() < end:
            client.spin_for(0.05)
    rejected = [line for line in proc.log().splitlines() if "rejected VoxelGrid" in line]
    assert len(rejected) == len(bad), proc.log()[-3000:]
    for label, line in zip(bad, rejected):
        assert label in line and f"keeping map {sequence}" in line, line
    req, _ = _good(client, scenarios, "panda_orientation")
    assert client.call(req).success


def test_two_clients_at_once_and_a_map_update_during_a_plan(node, scenarios):
    """Requests run one after the other (each answered correctly); a map arriving during a
    plan is installed at once, while the plan keeps the snapshot it started with."""
    proc, client = node
    *_, sequence = _publish(client, scenarios, "panda_orientation", proc)
    s = scenarios["panda_orientation"]
    # seed 500047, the original orientation problem 47: no planner solved it in 60 s (replaced
    # in the committed set, problem_sets/replacements.json), so it runs to the 4 s limit
    hard = make_problem(s, 500_047)
    other = PlanClient(name="second_client")
    assert other.wait_for_node(30)
    slow = client.request(
        s.robot.joint_names, hard.start, hard.goal, allowed_planning_time=4.0, seed=1
    )
    # the slow request's scene differs from the published map: plan it against its own map first
    occ_hard, grid = fine_map(s, hard)
    client.publish_map(occ_hard, grid)
    assert _wait_for_map(proc, sequence + 1)
    fast, _ = _good(client, scenarios, "panda_orientation")
    results = {}

    def call_slow():
        results["slow"] = client.call(slow)

    thread = threading.Thread(target=call_slow)
    t0 = time.monotonic()
    thread.start()
    time.sleep(1.0)  # the slow plan is running
    occ, grid3 = fine_map(s, load_problem(s, 3))
    other.publish_map(occ, grid3)  # a new map, from the second client, during the plan
    map_seen = _wait_for_map(proc, sequence + 2, timeout_s=2.5)
    t_map = time.monotonic() - t0
    results["fast"] = other.call(fast)  # queued behind the slow one
    thread.join(60)
    other.close()
    assert map_seen and t_map < 3.9, f"map installed {t_map:.2f} s after the slow request"
    assert results["slow"].error_code == R.TIMED_OUT, results["slow"].message
    assert results["fast"].success, results[
        "fast"
    ].message  # planned on the newest map (problem 3's scene)


@pytest.fixture()
def fresh_node(ros, tmp_path):
    procs = []

    def start(namespace="fresh", params_file=None, **parameters):
        proc = NodeProcess(
            ros, tmp_path / f"node{len(procs)}.log", parameters, params_file, namespace
        ).start()
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        proc.stop(5)


def test_map_published_before_the_node_starts_arrives_and_goes_stale(fresh_node, scenarios):
    client = PlanClient(namespace="latched", name="latched_client")
    try:
        _publish(client, scenarios, "panda_orientation")  # latched, no subscriber yet
        client.spin_for(0.5)
        proc = fresh_node(namespace="latched", map_timeout=6.0, scenarios=["panda_orientation"])
        assert client.wait_for_node(90), proc.log()
        assert _wait_for_map(proc, 1), proc.log()
        req, _ = _good(client, scenarios, "panda_orientation")
        res = client.call(req)
        assert res.success, res.message
        time.sleep(6.5)
        res = client.call(req)
        assert res.error_code == R.COLLISION_CHECKING_UNAVAILABLE and "stale" in res.message, (
            res.message
        )
    finally:
        client.close()


def test_point_cloud_input_becomes_a_map(fresh_node, scenarios):
    """Occupied points on /fresh/occupied_points are voxelised into a map the node plans on."""
    from lpo_planner.ros.conversions import points_to_point_cloud

    s = scenarios["panda_orientation"]
    p = load_problem(s, CASES["panda_orientation"][0])
    occ, grid = fine_map(s, p)
    points = grid.cell_centers_m()[occ]
    proc = fresh_node(
        scenarios=["panda_orientation"],
        pointcloud_topic="occupied_points",
        pointcloud_resolution=float(grid.resolution_m),
    )
    client = PlanClient(namespace="fresh", name="cloud_client")
    try:
        assert client.wait_for_node(90), proc.log()
        end = time.monotonic() + 20
        while client.cloud_pub.get_subscription_count() == 0 and time.monotonic() < end:
            client.spin_for(0.05)
        # a sensor driver's publisher: best effort (the node's default pointcloud_qos hears it)
        sensor_pub = client.create_publisher(
            PointCloud2, "occupied_points", qos_profile_sensor_data
        )
        end = time.monotonic() + 20
        while sensor_pub.get_subscription_count() == 0 and time.monotonic() < end:
            client.spin_for(0.05)
        cloud = points_to_point_cloud(points)
        end = time.monotonic() + 20
        while not _wait_for_map(proc, 1, timeout_s=0.5) and time.monotonic() < end:
            sensor_pub.publish(cloud)  # a sensor publishes again and again; best effort may drop
        assert _wait_for_map(proc, 1), proc.log()
        assert (
            f"PointCloud2 ({len(points)} points)" in proc.log()
            and f"{int(occ.sum())} occupied" in proc.log()
        )
        req, _ = _good(client, scenarios, "panda_orientation")
        res = client.call(req)
        assert res.success, res.message
    finally:
        client.close()


def test_a_cloud_that_sees_the_robot_does_not_put_the_start_in_collision(fresh_node, scenarios):
    """The cloud holds the scene and the arm itself (points at its envelope spheres' centres at
    the start); with the joint state published, the arm's points are removed before
    voxelisation, so the start is not in collision and the plan succeeds."""
    from lpo_planner.ros.conversions import points_to_point_cloud
    from lpo_planner.world.envelope import EnvelopeClearance
    from lpo_planner.world.self_filter import robot_point_mask

    s = scenarios["panda_orientation"]
    p = load_problem(s, CASES["panda_orientation"][0])
    occ, grid = fine_map(s, p)
    n_robot = len(s.envelope.spheres.radii_m)
    arm = EnvelopeClearance(s, np.zeros(0)).centres(p.start)[:n_robot]
    assert robot_point_mask(arm, s, p.start, 0.0).all()
    points = np.concatenate([grid.cell_centers_m()[occ], arm])
    proc = fresh_node(
        scenarios=["panda_orientation"],
        pointcloud_topic="occupied_points",
        pointcloud_resolution=float(grid.resolution_m),
        joint_state_timeout=0.0,
    )
    client = PlanClient(namespace="fresh", name="cloud_robot_client")
    try:
        assert client.wait_for_node(90), proc.log()
        end = time.monotonic() + 20
        while (
            client.joint_state_pub.get_subscription_count() == 0
            or client.cloud_pub.get_subscription_count() == 0
        ) and time.monotonic() < end:
            client.spin_for(0.05)
        for _ in range(10):  # a robot publishes its state continually; best effort may drop
            client.publish_joint_state(s.robot.joint_names, p.start)
            client.spin_for(0.05)
        client.cloud_pub.publish(points_to_point_cloud(points))
        assert _wait_for_map(proc, 1), proc.log()
        assert "on the robot removed" in proc.log(), proc.log()[-2000:]
        req, _ = _good(client, scenarios, "panda_orientation")
        res = client.call(req)
        assert res.success, res.message
    finally:
        client.close()


def test_point_clouds_cover_every_served_scenario_or_the_given_volume(scenarios):
    from lpo_planner.ros.node import cloud_grid

    grids = [scenarios[name].grid for name in ("panda_orientation", "panda_dual")]
    union = cloud_grid(grids, 0.0, [0.0])
    # the single arm's cube and the dual arm's, which reaches to x = 1 m: both are covered
    assert np.allclose(union.origin_m, (-0.75, -0.75, 0.0))
    assert np.all(union.max_corner_m >= (1.0 - 1e-9, 0.75 - 1e-9, 1.5 - 1e-9))
    assert union.resolution_m == min(g.resolution_m for g in grids)
    box = cloud_grid(grids, 0.05, [0.0, -0.5, 0.2, 1.0, 0.5, 1.2])
    assert box.shape == (20, 20, 20) and np.allclose(box.origin_m, (0.0, -0.5, 0.2))
    for bad in ([1.0, 2.0], [0, 0, 0, 1, 1, float("nan")], [0, 0, 0, -1, 1, 1]):
        with pytest.raises(ValueError):
            cloud_grid(grids, 0.05, bad)


def test_the_map_is_the_world_through_the_wire(node, fresh_node, scenarios):
    """A map cut around the start: the default node plans and says the path leaves the map; a
    node with unknown_space occupied refuses (-2); a node with include_fixed_objects names the
    shelf fixture_<k>. A request's velocity scaling factor bounds its trajectory's velocities."""
    from test_map_world import _cut_around_the_start, _start_in_the_shelf

    proc, client = node
    s = scenarios["panda_orientation"]
    p = load_problem(s, CASES["panda_orientation"][0])
    small = _cut_around_the_start(s, p.start, p.goal)
    before = proc.log().count(" from VoxelGrid")
    client.publish_map(np.zeros(small.shape, dtype=bool), small)
    assert _wait_for_map(proc, before + 1), proc.log()[-2000:]
    req, _ = _good(client, scenarios, "panda_orientation", planner="cbirrt2")
    res = client.call(req)
    assert res.success and res.left_map_volume, res.message
    assert "leaves the mapped volume" in res.message
    req.max_velocity_scaling_factor = 0.5
    slow = client.call(req)
    assert slow.success, slow.message
    v = np.array([pt.velocities for pt in slow.trajectory.points])
    assert np.all(np.abs(v) <= 0.5 * s.robot.velocity_limit_rad_s * (1 + 1e-6))

    occupied = fresh_node(
        namespace="occupied", scenarios=["panda_orientation"], unknown_space="occupied"
    )
    other = PlanClient(namespace="occupied", name="occupied_client")
    try:
        assert other.wait_for_node(90), occupied.log()
        other.publish_map(np.zeros(small.shape, dtype=bool), small)
        assert _wait_for_map(occupied, 1), occupied.log()
        res = other.call(_good(other, scenarios, "panda_orientation", planner="cbirrt2")[0])
        assert res.error_code == R.INVALID_MOTION_PLAN and res.left_map_volume, res.message
        assert "path refused" in res.message and not res.trajectory.points
    finally:
        other.close()

    fixtures = fresh_node(
        namespace="fixtures", scenarios=["panda_orientation"], include_fixed_objects=True
    )
    third = PlanClient(namespace="fixtures", name="fixtures_client")
    try:
        assert third.wait_for_node(90), fixtures.log()
        third.publish_map(np.zeros(s.grid.shape, dtype=bool), s.grid)
        assert _wait_for_map(fixtures, 1), fixtures.log()
        in_shelf = _start_in_the_shelf(s)
        res = third.call(third.request(s.robot.joint_names, in_shelf, p.goal, scenario=s.name))
        assert res.error_code == R.START_STATE_IN_COLLISION and "fixture_" in res.message
    finally:
        third.close()


def test_missing_model_stops_the_node_with_a_message(fresh_node, tmp_path):
    proc = fresh_node(models_dir=str(tmp_path / "no_models"))
    assert proc.process.wait(60) == 2
    log = proc.log()
    assert "cannot start" in log and "no_models" in log, log


def test_scenario_assignment_parameters_are_parsed_and_bad_entries_named():
    from lpo_planner.ros.node import SERVICE_PLANNERS, VALIDITY_HEADS, scenario_assignments

    assert scenario_assignments([""], "scenario_validity_heads", "head", VALIDITY_HEADS) == {}
    assert scenario_assignments(
        ["panda_dual=geometry", ""], "scenario_validity_heads", "head", VALIDITY_HEADS
    ) == {"panda_dual": "geometry"}
    assert scenario_assignments(
        ["panda_dual=cbirrt2"], "scenario_planners", "planner", SERVICE_PLANNERS
    ) == {"panda_dual": "cbirrt2"}
    for bad in ("panda_dual", "panda_dual=exact", "panda_triple=geometry"):
        with pytest.raises(
            ValueError, match=f"scenario_validity_heads entry '{bad}' is not 'scenario=head'"
        ):
            scenario_assignments([bad], "scenario_validity_heads", "head", VALIDITY_HEADS)


def test_config_file_lists_every_parameter_with_its_default():
    from lpo_planner.ros.node import PARAMETERS

    values = yaml.safe_load(CONFIG.read_text())["/**"]["ros__parameters"]
    assert values == {name: default for name, (default, _) in PARAMETERS.items()}


def test_sigterm_stops_the_node_cleanly(fresh_node):
    """Started with the shipped parameters file (one scenario, by a -p override)."""
    proc = fresh_node(params_file=CONFIG, scenarios=["panda_orientation"])
    client = PlanClient(namespace="fresh", name="sigterm_client")
    try:
        assert client.wait_for_node(90), proc.log()
    finally:
        client.close()
    t0 = time.monotonic()
    proc.process.send_signal(signal.SIGTERM)
    try:
        code = proc.process.wait(30)
    except subprocess.TimeoutExpired:
        proc.process.send_signal(
            signal.SIGUSR1
        )  # the node's faulthandler prints every thread's stack
        time.sleep(2)
        pytest.fail(
            "the node did not exit within 30 s of SIGTERM; its log and stacks:\n" + proc.log()
        )
    idle_exit_s = time.monotonic() - t0
    print(f"idle exit {idle_exit_s:.2f} s after SIGTERM")
    assert code == 0 and idle_exit_s < 2.0, proc.log()


class _RacingExecutor:
    """spin_once fails as rclpy's does when a signal shut the context after the ok() check."""

    def __init__(self, state: dict, fail_while_ok: bool = False):
        self.state, self.fail_while_ok, self.calls = state, fail_while_ok, 0

    def spin_once(self, timeout_sec):
        self.calls += 1
        if self.calls == 3:
            if not self.fail_while_ok:
                self.state["ok"] = False  # the SIGTERM handler ran rclpy.shutdown()
            raise RuntimeError("failed to initialize wait set: the given context is not valid")


def test_a_shutdown_racing_the_wait_set_ends_the_spin_and_other_errors_propagate():
    from lpo_planner.ros.node import spin_until_shutdown

    state = {"ok": True}
    executor = _RacingExecutor(state)
    spin_until_shutdown(executor, ok=lambda: state["ok"])
    assert executor.calls == 3
    state = {"ok": True}
    with pytest.raises(RuntimeError, match="context is not valid"):
        spin_until_shutdown(_RacingExecutor(state, fail_while_ok=True), ok=lambda: state["ok"])


def _fill(msg, values: dict):
    """Set message fields from a dict, as ros2 service call does (rosidl_runtime_py is not on
    PyPI)."""
    for key, value in values.items():
        if isinstance(value, dict):
            _fill(getattr(msg, key), value)
        else:
            setattr(msg, key, value)
    return msg


def test_the_printed_ros2_service_call_plans(node, scenarios):
    """The README's `lpo-planner service-call` output: its YAML request, parsed, plans."""
    from lpo_planner.ros.tools import service_call_text

    proc, client = node
    _publish(client, scenarios, "panda_dual", proc)
    text = service_call_text("panda_dual", CASES["panda_dual"][0], planner="cbirrt2")
    assert (
        text.startswith('ros2 service call /plan_path lpo_planner_msgs/srv/PlanPath "{')
        and "&id" not in text
    )
    body = yaml.safe_load(text.split(' "', 1)[1].rstrip('"'))
    res = client.call(_fill(PlanPath.Request(), body))
    assert res.success and res.scenario == "panda_dual" and res.planner == "cbirrt2", res.message


def test_the_readme_pose_goal_and_joint_states_calls_plan(node, scenarios):
    """The README's quickstart: the robot's state on /joint_states, then a plan to a cup pose
    with an empty start, as a service call and as an action goal (their YAML, parsed)."""
    from pathlib import Path

    from rclpy.action import ActionClient

    from lpo_planner_msgs.action import PlanPath as PlanPathAction

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text().splitlines()

    def body(prefix: str, needle: str = "") -> dict:
        """The YAML argument of the README line that starts with ``prefix`` (and holds
        ``needle``)."""
        line = next(x for x in readme if x.startswith(prefix) and needle in x)
        return yaml.safe_load(line.split(' "', 1)[1].split('"', 1)[0])

    proc, client = node
    assert CASES["panda_orientation"][0] == 3  # the README's publish-map problem
    _publish(client, scenarios, "panda_orientation", proc)
    state = _fill(
        JointState(), body("ros2 topic pub -r 10 /joint_states sensor_msgs/msg/JointState")
    )
    for _ in range(10):
        client.joint_state_pub.publish(state)
        client.spin_for(0.05)
    res = client.call(_fill(PlanPath.Request(), body("ros2 service call /plan_path", "goal_pose")))
    assert res.success and "goal from goal_pose" in res.message, res.message
    action = ActionClient(client, PlanPathAction, "plan_path")
    try:
        assert action.wait_for_server(timeout_sec=20)
        for _ in range(10):
            client.joint_state_pub.publish(state)
            client.spin_for(0.05)
        goal = _fill(PlanPathAction.Goal(), body("ros2 action send_goal --feedback /plan_path"))
        future = action.send_goal_async(goal)
        while not future.done():
            client.spin_for(0.01)
        result = future.result().get_result_async()
        while not result.done():
            client.spin_for(0.01)
        assert result.result().result.success, result.result().result.message
    finally:
        action.destroy()


def test_service_error_codes_match_the_srv_constants():
    from lpo_planner.service import ErrorCode

    for code in ErrorCode:
        assert getattr(R, code.name) == code.value, code.name
