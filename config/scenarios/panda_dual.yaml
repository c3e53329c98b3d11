# The paper's scenario 2 (section V-A): two Franka Pandas on a base box carry a tray (closed
# chain). Read by every lpo-planner command and the node; format: docs/scenarios.md.
seed_stream: 1

robot:
  name: dual_panda
  urdf: example-robot-data:panda_description/urdf/panda.urdf
  srdf: example-robot-data:panda_description/srdf/panda.srdf
  envelope_urdf: example-robot-data:panda_description/urdf/panda_collision.urdf
  planning_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
                    panda_joint6, panda_joint7]
  locked_joints: {panda_finger_joint1: 0.0325, panda_finger_joint2: 0.0325}
  base_box_m: [0.3, 0.9, 1.0]      # centred at the origin; each arm stands on it
  arms:                            # the configuration is [left (7), right (7)]
    - {prefix: left_, base_xyz_m: [0.0, 0.3, 0.5], tcp_frame: panda_hand_tcp}
    - {prefix: right_, base_xyz_m: [0.0, -0.3, 0.5], tcp_frame: panda_hand_tcp}
  grasp_links: [panda_hand, panda_leftfinger, panda_rightfinger]
  acceleration_limits_rad_s2: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
  jerk_limits_rad_s3: [7500, 7500, 7500, 7500, 7500, 7500, 7500]
  ready_rad: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]

constraint:
  - type: closed_chain             # T_left^-1 T_right = T_c (6 rows)
    frames: [left_panda_hand_tcp, right_panda_hand_tcp]
    relative_pose: tray_handles    # c = (tray length d1 m, handle length d2 m, handle angle th rad)
    condition:
      lower: [0.2, 0.02, 0.0]
      upper: [0.6, 0.1, 1.5707963267948966]
      default: [0.4, 0.06, 0.7853981633974483]

held_object:
  type: tray                       # 0.75 d1 x d1 x 0.01 m on the left hand, from c
  frame: left_panda_hand_tcp

grid:
  lower_m: [0.0, -0.5, 0.5]
  upper_m: [1.0, 0.5, 1.5]

fixtures:                          # two tables, top surface at z = 0.6 m, on pedestals
  - {center_m: [0.5, 0.6, 0.575], size_m: [0.5, 0.9, 0.05]}
  - {center_m: [0.5, 0.6, 0.275], size_m: [0.1, 0.1, 0.55]}
  - {center_m: [0.5, -0.6, 0.575], size_m: [0.5, 0.9, 0.05]}
  - {center_m: [0.5, -0.6, 0.275], size_m: [0.1, 0.1, 0.55]}

scenes:
  start_region_m: [[0.4, 0.45, 0.65], [0.6, 0.65, 0.75]]      # tray centre above one table
  goal_region_m: [[0.4, -0.65, 0.65], [0.6, -0.45, 0.75]]     # above the other
  clutter_region_m: [[0.3, -0.25, 0.65], [0.8, 0.25, 1.1]]
  boxes: 3
  box_edge_m: [0.05, 0.2]
  first_box_on_direct_path: true   # centred where the tray is halfway along the direct path
  goal_from_start: true            # the goal is walked from the start (one IK branch)
  level_endpoints: true            # the tray is level at start and goal

tiers:
  hard:                            # the tray from under a board over one table to the other
    boxes: 4
    box_edge_m: [0.08, 0.25]
    structure:
      - board: {center_xy_m: [0.58, 0.6], z_range_m: [0.95, 1.05], size_m: [0.34, 0.9, 0.04]}
      - board: {center_xy_m: [0.58, -0.6], z_range_m: [0.95, 1.05], size_m: [0.34, 0.9, 0.04]}
  foreign:
    start_region_m: [[0.35, 0.2, 0.6], [0.65, 0.6, 1.0]]
    goal_region_m: [[0.35, -0.6, 0.6], [0.65, -0.2, 1.0]]
    reach_m: [[0.2, -0.6, 0.5], [0.9, 0.6, 1.3]]

networks:
  latent_dim: 8

planner:
  fallback_replans: 100            # rejected candidate paths before CBiRRT2 takes over

data:
  label_max_iterations: 500
