<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>lpo_planner</name>
  <version>0.1.0</version>
  <description>
    Constrained motion planning with a learned latent manifold (LCBiRRT with latent path
    optimisation, LPO): a ROS 2 planning node, the lpo-planner command line tool and the
    ROS-free Python core.
  </description>
  <maintainer email="maintainer@example.com">lpo_planner maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>lpo_planner_msgs</exec_depend>

  <!-- Python libraries -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- PyTorch: the planner is tested with torch 2.13.0 (CPU) from PyPI; see requirements.txt
       (`pip install torch==2.13.0`) where rosdep's python3-torch is missing or too old. -->
  <exec_depend>python3-torch</exec_depend>
  <!-- Robot models and collision checking (the ROS packages of these libraries; on the PyPI
       route they are the wheels pin, coal and example-robot-data of requirements.txt). -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>coal</exec_depend>
  <exec_depend>example-robot-data</exec_depend>
  <!-- Optional: the OMPL peer of the benchmarks (PyPI ompl==2.0.1, Python bindings). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
