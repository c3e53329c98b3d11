"""``lpo_planner_node``: the ROS 2 adapter over ``lpo_planner.service.PlanningService``.

Topics and services (names are parameters; defaults relative to the node's namespace):

- subscribes ``voxel_map`` (``lpo_planner_msgs/VoxelGrid``; reliable, transient local, depth 1,
  so a map latched before the node started still arrives; received raw and deserialised only
  when its size fits ``max_map_cells``) and optionally ``pointcloud_topic``
  (``sensor_msgs/PointCloud2`` of occupied points, voxelised at ``pointcloud_resolution`` over
  the default scenario's workspace). Each valid map becomes an immutable ``MapSnapshot``
  (resampled onto every scenario's 32^3 model grid, SDF computed, both encoded by the
  networks); a bad map is logged and the previous one kept;
- serves ``plan_path`` (``lpo_planner_msgs/srv/PlanPath``): requests run one at a time (a
  mutually exclusive callback group; a second request waits its turn), against the snapshot
  current when they start, while maps keep arriving in their own callback group;
- publishes every successful trajectory on ``planned_trajectory``
  (``trajectory_msgs/JointTrajectory``) and its end-effector path and held object on
  ``planned_path_markers`` (``visualization_msgs/MarkerArray``, for RViz).

Models are loaded (and the networks warmed up) at start; a missing or mismatched model file, or
a parameter of the wrong type or range, makes the node exit with status 2 and one line naming
it. Parameters are read once: later changes are refused with a reason. SIGINT and SIGTERM cancel
a running plan (its client gets FAILURE, "shutting down") and stop the node within a second.

Bounded: map messages are size-checked before deserialisation (``max_map_cells``), a map's
collision obstacles are built once when it is installed, and the service keeps one planner per
(scenario, planner) and map (``lpo_planner.service``).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import rclpy
import torch
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState, PointCloud2
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from lpo_planner.learned.bundle import VALIDITY_HEADS
from lpo_planner.planning.factory import DEFAULT_MODELS_ROOT
from lpo_planner.robot_state import JointStateCache, StaleStateError
from lpo_planner.ros.conversions import (
    MAX_VOXEL_CELLS,
    path_to_joint_trajectory,
    point_cloud_to_points,
    voxel_grid_to_numpy,
)
from lpo_planner.ros.markers import path_markers
from lpo_planner.scenarios.definitions import SCENARIO_NAMES
from lpo_planner.service import (
    SERVICE_PLANNERS,
    PlanningService,
    PlanOutcome,
    PlanRequest,
    ServiceConfig,
    clip,
)
from lpo_planner.world.geometry import GridSpec
from lpo_planner.world.map_snapshot import MapSnapshot, build_snapshot
from lpo_planner.world.self_filter import robot_point_mask
from lpo_planner_msgs.action import PlanPath as PlanPathAction
from lpo_planner_msgs.msg import VoxelGrid
from lpo_planner_msgs.srv import PlanPath

JOINT_STATE_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE
)
"""Joint states: best effort hears both best-effort and reliable publishers."""
CLOUD_QOS = {
    "sensor_data": QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    ),
    "reliable": QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
    ),
}
"""Point cloud subscriptions (``pointcloud_qos``): a best-effort one also hears reliable
publishers, a reliable one hears only those."""


def pose_to_values(pose) -> list[float]:
    """A ``geometry_msgs/Pose`` as [x, y, z, qx, qy, qz, qw]."""
    p, o = pose.position, pose.orientation
    return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]


def cloud_grid(
    grids: Sequence[GridSpec], resolution_m: float, volume: Sequence[float]
) -> GridSpec:
    """The grid a point cloud is voxelised on: ``volume`` ([x_min, y_min, z_min, x_max, y_max,
    z_max], metres) or, when it is [0.0] / empty, the union of ``grids`` (every served
    scenario's workspace cube); cells of ``resolution_m`` (0: the finest of ``grids``).

    Raises:
        ValueError: a volume that is not 6 finite values with max > min.
    """
    res = float(resolution_m) or min(g.resolution_m for g in grids)
    volume = [float(v) for v in volume]
    if volume in ([], [0.0]):
        lower = np.min([g.origin_m for g in grids], axis=0)
        upper = np.max([g.max_corner_m for g in grids], axis=0)
    elif len(volume) == 6 and all(np.isfinite(volume)):
        lower, upper = np.array(volume[:3]), np.array(volume[3:])
    else:
        raise ValueError(f"pointcloud_volume must hold 6 finite values, got {volume}")
    return GridSpec.covering(lower, upper, res)


LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
"""QoS of the map topic (publisher and subscriber) and of the markers."""


def _float(description: str, lo: float, hi: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
    )


def _int(description: str, lo: int, hi: int) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)]
    )


def _text(description: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=description)


MESSAGE_OVERHEAD_BYTES = 65_536
"""A map message may exceed its data by this much (header, frame id, fields) before it is
refused."""
CLOUD_BYTES_PER_POINT = 32
"""A point cloud may carry up to ``max_map_cells`` points of this many bytes each."""
IMPLICIT_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters every rclpy node has; a params file setting them is not warned about."""

PARAMETERS = {
    "scenarios": (list(SCENARIO_NAMES), _text("scenarios served; their models load at start")),
    "default_scenario": (
        "panda_orientation",
        _text("scenario of requests with an empty scenario field"),
    ),
    "models_dir": ("", _text("folder with <scenario>/ model folders; empty: the shipped models")),
    "default_planner": (
        "lcbirrt_lpo",
        _text(f"planner of requests with an empty planner field: {', '.join(SERVICE_PLANNERS)}"),
    ),
    "scenario_planners": (
        ["panda_dual=cbirrt2", "panda_dual_orientation=cbirrt2", "ur5_orientation=cbirrt2"],
        _text("per-scenario default planners, 'scenario=planner', overriding default_planner"),
    ),
    "scenario_validity_heads": (
        [""],
        _text(
            "per-scenario validity networks of the learned planners, 'scenario=head': "
            "default, or geometry (the dual-arm models' more accurate, slower head)"
        ),
    ),
    "lpo_interval": (
        5,
        _int("LPO on every lpo_interval-th REACHED event when a request says 0", 1, 1000),
    ),
    "gamma": (0.8, _float("MoveNodeZ step size (paper Algorithm 3)", 1e-3, 100.0)),
    "n_max": (10, _int("MoveNodeZ steps (paper Algorithm 3)", 1, 1000)),
    "default_planning_time": (
        10.0,
        _float("time limit of requests that say 0 (the whole answer), s", 1e-3, 3600.0),
    ),
    "max_planning_time": (
        120.0,
        _float("largest time limit a request may ask for, s", 1e-3, 3600.0),
    ),
    "velocity_scaling": (1.0, _float("factor on the robot's joint velocity limits", 1e-3, 1.0)),
    "acceleration_scaling": (
        1.0,
        _float("factor on the Panda's joint acceleration limits", 1e-3, 1.0),
    ),
    "map_timeout": (
        0.0,
        _float("a map received longer ago than this is stale, s; 0: never stale", 0.0, 1e6),
    ),
    "joint_states_topic": (
        "joint_states",
        _text(
            "sensor_msgs/JointState of the robot; a request with an empty start plans from it; "
            "empty: off"
        ),
    ),
    "joint_state_timeout": (
        1.0,
        _float(
            "a joint state older than this is stale for an empty start, s; 0: never stale",
            0.0,
            1e6,
        ),
    ),
    "include_fixed_objects": (
        False,
        _text(
            "also check the scenario's own fixed objects (shelf / tables) as exact boxes, "
            "named fixture_<k>; off: the map is the world"
        ),
    ),
    "unknown_space": (
        "free",
        _text(
            "what space outside the latest map is: free (answers say when a path leaves the "
            "map) or occupied (such paths are refused)"
        ),
    ),
    "frame_id": (
        "world",
        _text("the planning frame: maps must be in it (an empty frame_id is taken as it)"),
    ),
    "map_topic": ("voxel_map", _text("lpo_planner_msgs/VoxelGrid input")),
    "pointcloud_topic": (
        "",
        _text("optional sensor_msgs/PointCloud2 of occupied points; empty: off"),
    ),
    "pointcloud_resolution": (
        0.0,
        _float("voxel edge for point clouds, m; 0: the finest served model cell", 0.0, 1.0),
    ),
    "pointcloud_volume": (
        [0.0],
        _text(
            "box voxelised from a point cloud, [x_min, y_min, z_min, x_max, y_max, z_max] in m; "
            "[0.0]: the union of the served scenarios' workspace cubes"
        ),
    ),
    "pointcloud_self_padding": (
        0.03,
        _float(
            "points within the robot's envelope (at its latest joint state) plus this are "
            "removed from a cloud, m; negative: keep them",
            -1.0,
            1.0,
        ),
    ),
    "pointcloud_qos": (
        "sensor_data",
        _text(
            "point cloud subscription: sensor_data (best effort, as sensor drivers publish) or "
            "reliable"
        ),
    ),
    "trajectory_topic": ("planned_trajectory", _text("trajectory_msgs/JointTrajectory output")),
    "markers_topic": ("planned_path_markers", _text("visualization_msgs/MarkerArray output")),
    "service_name": ("plan_path", _text("lpo_planner_msgs/srv/PlanPath service")),
    "action_name": (
        "plan_path",
        _text("lpo_planner_msgs/action/PlanPath action (feedback, cancel; one goal at a time)"),
    ),
    "seed": (
        0,
        _int("default seed of requests that say 0; 0: a fresh one each request", 0, 2**31 - 1),
    ),
    "max_map_cells": (
        MAX_VOXEL_CELLS,
        _int("largest accepted map, in cells (checked before allocating)", 1, 2**31 - 1),
    ),
    "torch_threads": (1, _int("torch CPU threads; 0 keeps torch's default", 0, 64)),
}
"""Every parameter: (default, descriptor). ``config/lpo_planner.yaml`` sets the same names."""


def scenario_assignments(items: list, parameter: str, what: str, known) -> dict[str, str]:
    """A list parameter of 'scenario=value' entries -> {scenario: value}; empty entries (a ROS
    string array cannot be declared empty) are skipped. Raises ValueError naming the parameter
    and the entry that is not 'scenario=value' with a known scenario and value."""
    out = {}
    for item in items:
        if not str(item):
            continue
        scenario, sep, value = str(item).partition("=")
        if not sep or scenario not in SCENARIO_NAMES or value not in known:
            raise ValueError(
                f"{parameter} entry {item!r} is not 'scenario={what}' with a known scenario "
                f"({', '.join(SCENARIO_NAMES)}) and {what} ({', '.join(known)})"
            )
        out[scenario] = value
    return out


class PlannerNode(Node):
    """The node; raises ValueError (a ``ModelError`` for model files) when it cannot start."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("lpo_planner", **node_kwargs)
        for name, (default, descriptor) in PARAMETERS.items():
            try:
                self.declare_parameter(name, default, descriptor)
            except ParameterException as exc:  # a wrong type or an out-of-range value
                raise ValueError(f"parameter {name}: {exc}") from None
        unknown = sorted(set(self._parameter_overrides) - set(PARAMETERS) - IMPLICIT_PARAMETERS)
        if unknown:
            self.get_logger().warning(
                f"ignoring unknown parameters {', '.join(unknown)} "
                f"(known: {', '.join(PARAMETERS)})"
            )
        # every parameter is read here, once: a later change would be silently ignored, so
        # refuse it
        self.add_on_set_parameters_callback(self._refuse_parameter_change)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if p["torch_threads"]:
            torch.set_num_threads(int(p["torch_threads"]))
        self.frame_id = str(p["frame_id"])
        self.max_map_cells = int(p["max_map_cells"])
        self.scenario_planners = scenario_assignments(
            p["scenario_planners"], "scenario_planners", "planner", SERVICE_PLANNERS
        )
        validity_heads = scenario_assignments(
            p["scenario_validity_heads"], "scenario_validity_heads", "head", VALIDITY_HEADS
        )
        config = ServiceConfig(
            scenarios=tuple(p["scenarios"]),
            default_scenario=p["default_scenario"],
            models_dir=Path(p["models_dir"]) if p["models_dir"] else DEFAULT_MODELS_ROOT,
            default_planner=p["default_planner"],
            lpo_interval=int(p["lpo_interval"]),
            gamma=float(p["gamma"]),
            n_max=int(p["n_max"]),
            default_planning_time_s=float(p["default_planning_time"]),
            max_planning_time_s=float(p["max_planning_time"]),
            velocity_scaling=float(p["velocity_scaling"]),
            acceleration_scaling=float(p["acceleration_scaling"]),
            map_timeout_s=float(p["map_timeout"]),
            include_fixed_objects=bool(p["include_fixed_objects"]),
            unknown_space=str(p["unknown_space"]),
            seed=int(p["seed"]),
            validity_heads=validity_heads,
        )
        t0 = time.perf_counter()
        self.service = PlanningService(config)
        self.get_logger().info(
            f"loaded models of {', '.join(config.scenarios)} from {config.models_dir} in "
            f"{time.perf_counter() - t0:.2f} s (warm-up {self.service.warm_up_time_s:.2f} s)"
        )
        self._snapshot: MapSnapshot | None = None
        self._sequence = 0
        self._map_lock = threading.Lock()
        self.map_errors = 0
        self._rejected_map = ""
        """Why the latest map received was refused ("" when it was installed)."""

        map_group, plan_group = MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup()
        # raw: a message's size is checked before rclpy deserialises it (and copies its data)
        self.create_subscription(
            VoxelGrid,
            p["map_topic"],
            self._on_voxel_grid,
            LATCHED,
            callback_group=map_group,
            raw=True,
        )
        if p["pointcloud_topic"]:
            self.cloud_grid = cloud_grid(
                [s.grid for s in self.service.scenarios.values()],
                float(p["pointcloud_resolution"]),
                list(p["pointcloud_volume"]),
            )
            if int(np.prod(self.cloud_grid.shape)) > self.max_map_cells:
                raise ValueError(
                    f"pointcloud_volume at pointcloud_resolution makes {self.cloud_grid.shape} "
                    f"cells, more than max_map_cells ({self.max_map_cells})"
                )
            self.cloud_self_padding = float(p["pointcloud_self_padding"])
            self.create_subscription(
                PointCloud2,
                p["pointcloud_topic"],
                self._on_point_cloud,
                CLOUD_QOS[p["pointcloud_qos"]],
                callback_group=map_group,
                raw=True,
            )
        self.joint_states = None
        if p["joint_states_topic"]:
            self.joint_states = JointStateCache(float(p["joint_state_timeout"]))
            self.create_subscription(
                JointState,
                p["joint_states_topic"],
                self._on_joint_state,
                JOINT_STATE_QOS,
                callback_group=MutuallyExclusiveCallbackGroup(),  # never behind a map install
            )
        self.trajectory_pub = self.create_publisher(JointTrajectory, p["trajectory_topic"], 10)
        self.marker_pub = self.create_publisher(MarkerArray, p["markers_topic"], LATCHED)
        self.create_service(PlanPath, p["service_name"], self._on_plan, callback_group=plan_group)
        self._plan_lock = threading.Lock()  # one plan at a time: service requests and goals
        self.action_server = ActionServer(
            self,
            PlanPathAction,
            p["action_name"],
            execute_callback=self._execute_goal,
            goal_callback=self._on_goal,
            cancel_callback=self._on_cancel,
            callback_group=ReentrantCallbackGroup(),
        )
        self.get_logger().info(
            f"serving {self.resolve_service_name(p['service_name'])}; waiting for maps on "
            f"{self.resolve_topic_name(p['map_topic'])}"
        )

    def _refuse_parameter_change(self, parameters) -> SetParametersResult:
        names = ", ".join(p.name for p in parameters)
        return SetParametersResult(
            successful=False,
            reason=(
                "lpo_planner reads its parameters at start-up only; "
                f"restart the node to change {names}"
            ),
        )

    def cancel_plans(self) -> None:
        """Cancel the running plan (it answers FAILURE) and refuse new ones: for a shutdown."""
        self.service.cancel()

    # --------------------------------------------------------------------------------- maps
    @property
    def snapshot(self) -> MapSnapshot | None:
        """The current map snapshot (None before the first valid map)."""
        return self._snapshot

    def _install(
        self, occupancy: np.ndarray, grid: GridSpec, frame_id: str, stamp_s: float, source: str
    ) -> None:
        received = time.monotonic()
        with self._map_lock:
            self._sequence += 1
            snapshot = build_snapshot(
                occupancy,
                grid,
                list(self.service.scenarios.values()),
                self._sequence,
                frame_id,
                stamp_s,
                received,
            )
            snapshot = self.service.encode_snapshot(
                snapshot
            )  # the networks' grid features, once per map
            self._snapshot = snapshot  # one reference swap: a running plan keeps its own snapshot
            self._rejected_map = ""
        self.get_logger().info(
            f"map {snapshot.sequence} from {source}: "
            f"{grid.shape[0]}x{grid.shape[1]}x{grid.shape[2]} cells of "
            f"{grid.resolution_m * 100:.2f} cm, {snapshot.occupied_cells} occupied; "
            "snapshot ready in "
            f"{(time.monotonic() - received) * 1e3:.1f} ms"
        )

    def _check_frame(self, frame_id: str, what: str) -> str:
        frame = frame_id or self.frame_id
        if frame != self.frame_id:
            raise ValueError(
                f"{what} is in frame {clip(repr(frame_id))}, "
                f"the planner plans in {self.frame_id!r} "
                "(no tf lookup)"
            )
        return frame

    def _reject(self, what: str, exc: Exception) -> None:
        self.map_errors += 1
        kept = f"keeping map {self._snapshot.sequence}" if self._snapshot else "no map yet"
        self._rejected_map = clip(f"{what}: {exc}", 300)
        self.get_logger().error(f"rejected {self._rejected_map} ({kept})")

    def _deserialize(self, raw: bytes, msg_type, limit_bytes: int):
        """A raw message, refused before deserialisation when it is larger than ``limit_bytes``."""
        if len(raw) > limit_bytes:
            raise ValueError(
                f"message of {len(raw)} bytes exceeds the limit of {limit_bytes} bytes "
                f"(max_map_cells {self.max_map_cells} "
                f"plus {MESSAGE_OVERHEAD_BYTES} bytes of header)"
            )
        return deserialize_message(raw, msg_type)

    def _on_voxel_grid(self, raw: bytes) -> None:
        try:
            msg = self._deserialize(raw, VoxelGrid, self.max_map_cells + MESSAGE_OVERHEAD_BYTES)
            frame = self._check_frame(msg.header.frame_id, "VoxelGrid")
            occupancy, origin, resolution = voxel_grid_to_numpy(msg, self.max_map_cells)
            grid = GridSpec(origin, resolution, occupancy.shape)
            self._install(
                occupancy,
                grid,
                frame,
                msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                "VoxelGrid",
            )
        except Exception as exc:  # noqa: BLE001 - a bad map never stops the node
            self._reject("VoxelGrid", exc)

    def _on_point_cloud(self, raw: bytes) -> None:
        try:
            msg = self._deserialize(
                raw,
                PointCloud2,
                CLOUD_BYTES_PER_POINT * self.max_map_cells + MESSAGE_OVERHEAD_BYTES,
            )
            frame = self._check_frame(msg.header.frame_id, "PointCloud2")
            points = point_cloud_to_points(msg, max_points=self.max_map_cells)
            points, removed = self._without_robot(points)
            grid = self.cloud_grid
            cells = np.floor(grid.world_to_index(points))
            # kept in float until inside the grid: far or non-finite points cannot overflow the
            # cast
            idx = cells[np.all((cells >= 0) & (cells < grid.shape_array), axis=1)].astype(np.int64)
            occupancy = np.zeros(grid.shape, dtype=bool)
            occupancy[idx[:, 0], idx[:, 1], idx[:, 2]] = True
            self._install(
                occupancy,
                grid,
                frame,
                msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                f"PointCloud2 ({len(points)} points"
                + (f", {removed} on the robot removed)" if removed else ")"),
            )
        except Exception as exc:  # noqa: BLE001
            self._reject("PointCloud2", exc)

    def _without_robot(self, points: np.ndarray) -> tuple[np.ndarray, int]:
        """The cloud without the points on the robot at its latest joint state (every served
        robot whose joints are all current), and how many were removed."""
        padding = self.cloud_self_padding
        if self.joint_states is None or padding < 0 or not len(points):
            return points, 0
        on_robot = np.zeros(len(points), dtype=bool)
        seen = set()
        for scenario in self.service.scenarios.values():
            names = tuple(scenario.robot.joint_names)
            if names in seen:
                continue
            seen.add(names)
            try:
                q = self.joint_states.configuration(names)
            except StaleStateError:
                continue  # not this robot, or no current state: nothing to remove
            on_robot |= robot_point_mask(points, scenario, q, padding)
        return points[~on_robot], int(on_robot.sum())

    def _on_joint_state(self, msg: JointState) -> None:
        self.joint_states.update(list(msg.name), list(msg.position))

    # --------------------------------------------------------------------------------- plans
    def _on_goal(self, goal_request) -> GoalResponse:
        """Accept a goal only while no plan runs (the action's documented policy)."""
        if self._plan_lock.locked():
            self.get_logger().info("plan_path action: goal rejected, a plan is running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        self.service.cancel_request()
        return CancelResponse.ACCEPT

    def _execute_goal(self, goal_handle):
        """Plan an accepted goal, with feedback every ``FEEDBACK_PERIOD_S``."""
        result = PlanPathAction.Result()
        if not self._plan_lock.acquire(blocking=False):  # a service request got there first
            result.error_code, result.message = PlanPath.Response.FAILURE, "a plan is running"
            goal_handle.abort()
            return result
        try:
            t0 = time.perf_counter()
            done = threading.Event()

            def feed() -> None:
                while not done.wait(FEEDBACK_PERIOD_S):
                    phase, iterations, replans, trees = self.service.progress()
                    feedback = PlanPathAction.Feedback()
                    feedback.elapsed_time = time.perf_counter() - t0
                    feedback.phase = phase
                    feedback.iterations, feedback.replans = iterations, replans
                    feedback.tree_sizes = [int(n) for n in trees]
                    goal_handle.publish_feedback(feedback)

            feeder = threading.Thread(target=feed, daemon=True)
            feeder.start()
            try:
                result = self._answer(goal_handle.request, result)
            finally:
                done.set()
                feeder.join()
        finally:
            self._plan_lock.release()
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _on_plan(
        self, request: PlanPath.Request, response: PlanPath.Response
    ) -> PlanPath.Response:
        with self._plan_lock:  # waits for a running goal
            return self._answer(request, response)

    def _answer(self, request, response):
        """Plan a service request or an action goal (the same fields) into ``response`` (a
        service response or an action result); every request gets an answer."""
        try:
            return self._plan(request, response)
        except Exception as exc:  # noqa: BLE001 - every request gets an answer
            self.get_logger().error(f"plan_path: internal error: {type(exc).__name__}: {exc}")
            fresh = type(response)()
            fresh.error_code, fresh.message = (
                PlanPath.Response.FAILURE,
                f"internal error: {type(exc).__name__}: {exc}",
            )
            return fresh

    def _plan(self, request, response):
        t0 = time.perf_counter()
        scenario = request.scenario or self.service.config.default_scenario
        planner = request.planner or self.scenario_planners.get(scenario, "")
        outcome = self.service.plan(
            PlanRequest(
                list(request.start.name),
                list(request.start.position),
                list(request.goal.name),
                list(request.goal.position),
                scenario=request.scenario,
                planner=planner,
                condition=list(request.condition),
                lpo_interval=int(request.lpo_interval),
                allowed_planning_time_s=float(request.allowed_planning_time),
                seed=int(request.seed),
                goal_pose=pose_to_values(request.goal_pose),
                goal_position_tolerance_m=float(request.goal_position_tolerance),
                goal_orientation_tolerance_rad=float(request.goal_orientation_tolerance),
                max_velocity_scaling_factor=float(request.max_velocity_scaling_factor),
                max_acceleration_scaling_factor=float(request.max_acceleration_scaling_factor),
            ),
            self._snapshot,
            self._rejected_map,
            self.joint_states,
        )
        self._fill(response, outcome)
        response.planning_time = time.perf_counter() - t0
        line = (
            f"plan_path {clip(outcome.scenario or scenario or '?')}/"
            f"{clip(outcome.planner or planner or '?')}: "
            f"{outcome.error_code.name} ({outcome.error_code.value}) "
            f"in {response.planning_time:.3f} s: "
            f"{outcome.message}"
        )
        if not outcome.success:
            self.get_logger().warning(line)
        else:
            self.get_logger().info(line)
            self.trajectory_pub.publish(response.trajectory)
            try:
                scenario_obj = self.service.scenarios[outcome.scenario]
                self.marker_pub.publish(
                    path_markers(
                        scenario_obj,
                        outcome.result.path,
                        outcome.condition,
                        outcome.frame_id,
                        self.get_clock().now().to_msg(),
                    )
                )
            except Exception as exc:  # noqa: BLE001 - markers are a courtesy
                self.get_logger().error(f"could not publish markers: {exc}")
        return response

    def _fill(self, response: PlanPath.Response, outcome: PlanOutcome) -> None:
        response.success = outcome.success
        response.error_code = int(outcome.error_code)
        response.message = outcome.message
        response.scenario = outcome.scenario
        response.planner = outcome.planner
        response.seed = int(outcome.seed)
        response.left_map_volume = outcome.left_map_volume
        r = outcome.result
        if r is None:
            return
        response.search_time = float(r.search_time_s)
        response.check_time = float(r.check_time_s)
        response.replans = int(r.replans)
        response.moved_waypoints = int(r.moved_waypoints)
        response.moves_succeeded = int(r.moves_succeeded)
        if outcome.success and r.trajectory is not None:
            tr = r.trajectory
            response.trajectory = path_to_joint_trajectory(
                outcome.joint_names,
                tr.times_s,
                tr.positions,
                tr.velocities,
                tr.accelerations,
                frame_id=outcome.frame_id,
            )
            response.num_waypoints = len(tr.times_s)
            response.path_length = float(r.path_length_rad)


FEEDBACK_PERIOD_S = 0.2
"""Period of the action's feedback, seconds (5 Hz)."""
SPIN_PERIOD_S = 0.1
"""Longest wait of the node's executor between checks for a shutdown (SIGINT / SIGTERM)."""
CANCEL_GRACE_S = 1.0
"""After a stop request, how long the node keeps spinning so a cancelled plan's answer is sent."""


def spin_until_shutdown(executor, ok: Callable[[], bool] = rclpy.ok) -> None:
    """Spin ``executor`` until ``ok()`` turns false (a stop request, or the context shut down).

    A shutdown of the context landing between the ``ok()`` check and the executor building its
    wait set makes the latter raise RCLError ("the given context is not valid"): that is a
    shutdown, not a crash. Any error while ``ok()`` still holds propagates.
    """
    while ok():
        try:
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception:
            if ok():
                raise


def main(args: list[str] | None = None, fast_exit: bool = True) -> int:
    """Console script ``lpo_planner_node``: run until SIGINT / SIGTERM; exit 2 when it cannot
    start.

    With ``fast_exit`` the process ends right after the node, the executor and the ROS context
    are shut down and the output flushed (``os._exit``): the interpreter's own teardown of torch,
    Pinocchio, Coal and the DDS threads took another second, and nothing is left to release.
    """
    code = _run(args)
    if fast_exit:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def _run(args: list[str] | None) -> int:
    # kill -USR1 <pid> prints every thread's stack to stderr (for a node that seems stuck)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    # SIGINT / SIGTERM only ask the spin loop to stop; the context is shut down here, after the
    # executor and the node. rclpy's own handlers shut it down from the signal, racing the
    # executor's wait set: an RCLError (once in CI), and 5 of 31 demo runs ended in a
    # segmentation fault on the way out (0 of 28 since)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - e.g. a malformed --params-file
        print(
            "lpo_planner_node: cannot start: "
            f"{str(exc).strip().splitlines()[0] if str(exc).strip() else exc!r}",
            file=sys.stderr,
        )
        return 2
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node = None
    try:
        try:
            node = PlannerNode()
        except ValueError as exc:
            print(f"lpo_planner_node: cannot start: {exc}", file=sys.stderr)
            return 2
        executor = MultiThreadedExecutor(num_threads=6)
        executor.add_node(node)
        try:
            # spin_once with a timeout rather than spin(): the loop sees a stop request within
            # SPIN_PERIOD_S (a blocked wait is not woken by a signal)
            spin_until_shutdown(executor, ok=lambda: rclpy.ok() and not stop.is_set())
            # a running plan is cancelled and its answer sent while the transport is up
            node.cancel_plans()
            end = time.monotonic() + CANCEL_GRACE_S
            spin_until_shutdown(
                executor, ok=lambda: rclpy.ok() and node.service.busy and time.monotonic() < end
            )
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown(
                timeout_sec=0.5
            )  # bounded: a callback still running does not hold the exit
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
