# The paper's scenario 1 (section V-A): one Franka Panda keeps a held cup upright.
# Read by every lpo-planner command and the node; the format is described in docs/scenarios.md.
seed_stream: 0            # random stream of this scenario's scenes and problems (unique)

robot:
  name: panda
  urdf: example-robot-data:panda_description/urdf/panda.urdf
  srdf: example-robot-data:panda_description/srdf/panda.srdf
  envelope_urdf: example-robot-data:panda_description/urdf/panda_collision.urdf  # capsules
  planning_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
                    panda_joint6, panda_joint7]
  locked_joints: {panda_finger_joint1: 0.0325, panda_finger_joint2: 0.0325}   # fingers open, m
  arms:
    - {prefix: "", tcp_frame: panda_hand_tcp}
  grasp_links: [panda_hand, panda_leftfinger, panda_rightfinger]
  acceleration_limits_rad_s2: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]   # Franka's datasheet
  jerk_limits_rad_s3: [7500, 7500, 7500, 7500, 7500, 7500, 7500]
  ready_rad: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]      # the SRDF's "default"

constraint:
  - type: axis_fixed        # the TCP's x axis stays vertical: the cup stays upright (2 rows)
    frame: panda_hand_tcp
    local_axis: [1, 0, 0]
    world_axis: [0, 0, 1]

held_object:
  type: cylinder            # a cup grasped from the side, its axis along the TCP's x
  frame: panda_hand_tcp
  axis: x
  radius_m: 0.03
  length_m: 0.1

grid:                       # the networks' voxel grid, 32^3 cubic cells
  lower_m: [-0.75, -0.75, 0.0]
  upper_m: [0.75, 0.75, 1.5]

fixtures:                   # a shelf board in front of the arm on two side walls
  - {center_m: [0.6, 0.0, 0.45], size_m: [0.3, 0.8, 0.04]}
  - {center_m: [0.6, 0.42, 0.35], size_m: [0.3, 0.04, 0.7]}
  - {center_m: [0.6, -0.42, 0.35], size_m: [0.3, 0.04, 0.7]}

scenes:                     # the training scenes and the standard problems
  start_region_m: [[0.5, -0.2, 0.2], [0.62, 0.2, 0.3]]    # hand TCP under the board
  goal_region_m: [[0.45, -0.2, 0.6], [0.6, 0.2, 0.8]]     # above it
  clutter_region_m: [[0.2, -0.6, 0.1], [0.8, 0.6, 1.0]]
  boxes: 3
  box_edge_m: [0.05, 0.2]

tiers:
  hard:                     # the cup from deep under the board into a closed compartment above
    start_region_m: [[0.6, -0.25, 0.12], [0.7, 0.25, 0.25]]
    goal_region_m: [[0.58, -0.25, 0.55], [0.68, 0.25, 0.68]]
    boxes: 6
    box_edge_m: [0.08, 0.25]
    structure:
      - box: {center_m: [0.6, 0.0, 0.85], size_m: [0.3, 0.8, 0.04]}     # an upper board
      - box: {center_m: [0.6, 0.42, 0.79], size_m: [0.3, 0.04, 0.18]}
      - box: {center_m: [0.6, -0.42, 0.79], size_m: [0.3, 0.04, 0.18]}
      - window_panel:       # front panels of the two compartments, one window each
          {axis: 0, at_m: 0.44, lower_m: [-0.44, 0.0], upper_m: [0.44, 0.43],
           window_size_m: [[0.26, 0.34], [0.22, 0.30]], window_centre_m: [[-0.15, 0.15], [0.12, 0.28]]}
      - window_panel:
          {axis: 0, at_m: 0.44, lower_m: [-0.44, 0.47], upper_m: [0.44, 0.83],
           window_size_m: [[0.26, 0.34], [0.22, 0.30]], window_centre_m: [[-0.15, 0.15], [0.55, 0.72]]}
  foreign:                  # no fixtures, boxes anywhere in reach, one-cell clutter
    start_region_m: [[0.3, -0.5, 0.1], [0.7, 0.5, 0.5]]
    goal_region_m: [[0.3, -0.5, 0.5], [0.7, 0.5, 0.9]]
    reach_m: [[-0.3, -0.8, 0.0], [0.8, 0.8, 1.2]]

networks:
  latent_dim: 5             # n - l of the paper (a model may set its own)

planner:
  fallback_replans: 0       # CBiRRT2 is no help where the latent search struggles here

data:
  label_max_iterations: 500 # Newton steps per projection in data generation
