# Parameters of lpo_planner_node (ros2 run lpo_planner lpo_planner_node --ros-args --params-file <this file>).
# Every value here is the node's built-in default; each parameter's description and range are
# declared on the node (ros2 param describe /lpo_planner <name>) and listed in the README.
/**:
  ros__parameters:
    # scenarios served; their models load at start
    scenarios: [panda_orientation, panda_dual, panda_dual_orientation, ur5_orientation]
    # scenario of requests with an empty scenario field
    default_scenario: panda_orientation
    # folder with <scenario>/ model folders; empty: the shipped models
    models_dir: ''
    # planner of requests with an empty planner field: lcbirrt_lpo, lcbirrt, latent_sampling, cbirrt2, precomputed_graph
    default_planner: lcbirrt_lpo
    # per-scenario default planners, 'scenario=planner', overriding default_planner
    scenario_planners: [panda_dual=cbirrt2, panda_dual_orientation=cbirrt2, ur5_orientation=cbirrt2]
    # per-scenario validity networks of the learned planners, 'scenario=head': default, or geometry (the dual-arm models' more accurate, slower head)
    scenario_validity_heads: ['']
    # LPO on every lpo_interval-th REACHED event when a request says 0
    lpo_interval: 5
    # MoveNodeZ step size (paper Algorithm 3)
    gamma: 0.8
    # MoveNodeZ steps (paper Algorithm 3)
    n_max: 10
    # time limit of requests that say 0 (the whole answer), s
    default_planning_time: 10.0
    # largest time limit a request may ask for, s
    max_planning_time: 120.0
    # factor on the Panda's joint velocity limits
    velocity_scaling: 1.0
    # factor on the Panda's joint acceleration limits
    acceleration_scaling: 1.0
    # a map received longer ago than this is stale, s; 0: never stale
    map_timeout: 0.0
    # sensor_msgs/JointState of the robot; a request with an empty start plans from it; empty: off
    joint_states_topic: joint_states
    # a joint state older than this is stale for an empty start, s; 0: never stale
    joint_state_timeout: 1.0
    # also check the scenario's own fixed objects (shelf / tables) as exact boxes, named
    # fixture_<k>; off: the map is the world
    include_fixed_objects: false
    # what space outside the latest map is: free (answers say when a path leaves the map) or
    # occupied (such paths are refused)
    unknown_space: free
    # the planning frame: maps must be in it (an empty frame_id is taken as it)
    frame_id: world
    # lpo_planner_msgs/VoxelGrid input
    map_topic: voxel_map
    # optional sensor_msgs/PointCloud2 of occupied points; empty: off
    pointcloud_topic: ''
    # voxel edge for point clouds, m; 0: the finest served model cell
    pointcloud_resolution: 0.0
    # box voxelised from a point cloud, [x_min, y_min, z_min, x_max, y_max, z_max] in m; [0.0]:
    # the union of the served scenarios' workspace cubes
    pointcloud_volume: [0.0]
    # points within the robot's envelope (at its latest joint state) plus this are removed from
    # a cloud, m; negative: keep them
    pointcloud_self_padding: 0.03
    # point cloud subscription: sensor_data (best effort, as sensor drivers publish) or reliable
    pointcloud_qos: sensor_data
    # trajectory_msgs/JointTrajectory output
    trajectory_topic: planned_trajectory
    # visualization_msgs/MarkerArray output
    markers_topic: planned_path_markers
    # lpo_planner_msgs/srv/PlanPath service
    service_name: plan_path
    # lpo_planner_msgs/action/PlanPath action (feedback, cancel; one goal at a time)
    action_name: plan_path
    # default seed of requests that say 0; 0: a fresh one each request
    seed: 0
    # largest accepted map, in cells (checked before allocating)
    max_map_cells: 2097152
    # torch CPU threads; 0 keeps torch's default
    torch_threads: 1
