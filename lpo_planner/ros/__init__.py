"""ROS 2 adapter of lpo_planner.

The only part of the package that imports rclpy and message packages. It stays thin:

- ``conversions``: the one place where messages are converted to and from numpy arrays
  (``VoxelGrid`` <-> occupancy grid, ``JointState`` -> configuration, path ->
  ``JointTrajectory``), with the validation of everything that arrives from the wire.
- ``node``: the planning node (parameters, topics, the ``PlanPath`` service), which delegates
  the work to the ROS-free core.

Nothing is imported here, so ``import lpo_planner.ros.conversions`` does not start a node.
"""
