# A UR5 (example-robot-data's ur5_gripper: the arm with a two-finger gripper on tool0) keeps a
# held cup upright, on its own scenes: a shelf in front of it and random boxes. The second robot
# of lpo_planner, walked through in README "Add your robot"; format: docs/scenarios.md.
seed_stream: 3

robot:
  name: ur5
  urdf: example-robot-data:ur_description/urdf/ur5_gripper.urdf
  srdf: example-robot-data:ur_description/srdf/ur5_gripper.srdf
  envelope_urdf: ur5_orientation/ur5_gripper_capsules.urdf   # lpo-planner fit-envelope
  planning_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
                    wrist_2_joint, wrist_3_joint]
  arms:
    - {prefix: "", tcp_frame: tool0}
  grasp_links: [tool0, wrist_3_link, ee_link]
  acceleration_limits_rad_s2: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]   # ours: UR publishes none
  jerk_limits_rad_s3: [500, 500, 500, 500, 500, 500]           # ours
  ready_rad: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]

constraint:
  - type: axis_fixed        # tool0's y axis (the cup's axis) stays vertical (2 rows)
    frame: tool0
    local_axis: [0, 1, 0]
    world_axis: [0, 0, 1]

held_object:
  type: cylinder            # a cup between the fingers (inner faces 2.75 cm from the axis)
  frame: tool0
  axis: y
  radius_m: 0.025
  length_m: 0.1
  offset_m: 0.04            # along tool0's z, the approach direction

grid:
  lower_m: [-0.75, -0.75, 0.0]
  upper_m: [0.75, 0.75, 1.5]

fixtures:                   # a shelf board at z = 0.3 m in front of the arm on two side walls
  - {center_m: [0.5, 0.0, 0.3], size_m: [0.3, 0.8, 0.04]}
  - {center_m: [0.5, 0.42, 0.25], size_m: [0.3, 0.04, 0.5]}
  - {center_m: [0.5, -0.42, 0.25], size_m: [0.3, 0.04, 0.5]}

scenes:
  start_region_m: [[0.4, -0.2, 0.1], [0.52, 0.2, 0.2]]     # tool0 under the board
  goal_region_m: [[0.35, -0.2, 0.45], [0.5, 0.2, 0.65]]    # above it
  clutter_region_m: [[0.1, -0.6, 0.05], [0.7, 0.6, 0.9]]
  boxes: 3
  box_edge_m: [0.05, 0.2]

tiers:
  hard:                     # from deep under the board into a closed compartment above
    start_region_m: [[0.45, -0.2, 0.08], [0.55, 0.2, 0.16]]
    goal_region_m: [[0.43, -0.2, 0.42], [0.53, 0.2, 0.55]]
    boxes: 6
    box_edge_m: [0.08, 0.25]
    structure:
      - box: {center_m: [0.5, 0.0, 0.7], size_m: [0.3, 0.8, 0.04]}
      - box: {center_m: [0.5, 0.42, 0.6], size_m: [0.3, 0.04, 0.2]}
      - box: {center_m: [0.5, -0.42, 0.6], size_m: [0.3, 0.04, 0.2]}
      - window_panel:
          {axis: 0, at_m: 0.34, lower_m: [-0.44, 0.0], upper_m: [0.44, 0.28],
           window_size_m: [[0.26, 0.34], [0.2, 0.26]], window_centre_m: [[-0.15, 0.15], [0.12, 0.16]]}
      - window_panel:
          {axis: 0, at_m: 0.34, lower_m: [-0.44, 0.32], upper_m: [0.44, 0.68],
           window_size_m: [[0.26, 0.34], [0.22, 0.30]], window_centre_m: [[-0.15, 0.15], [0.44, 0.56]]}
  foreign:
    start_region_m: [[0.2, -0.5, 0.05], [0.6, 0.5, 0.4]]
    goal_region_m: [[0.2, -0.5, 0.45], [0.6, 0.5, 0.8]]
    reach_m: [[-0.3, -0.8, 0.0], [0.8, 0.8, 1.0]]

networks:
  latent_dim: 4             # n - l: 6 joints, 2 constraint rows

planner:
  fallback_replans: 0

data:
  label_max_iterations: 500
