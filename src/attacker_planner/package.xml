<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>attacker_planner</name>
  <version>0.1.0</version>
  <description>Monte Carlo planner (HAS and DSS rollouts), naive potential-field planner and the planner node.</description>
  <maintainer email="maintainers@swarm-infiltration.invalid">swarm-infiltration maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>swarm_msgs_py</exec_depend>
  <exec_depend>swarm_sim</exec_depend>
  <exec_depend>swarm_models</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2bag</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
