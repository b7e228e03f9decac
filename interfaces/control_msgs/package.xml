<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>control_msgs</name>
  <!-- The upstream release whose interface definitions these are (ros-controls/control_msgs, jazzy). -->
  <version>5.8.0</version>
  <description>
    A subset of the control_msgs interfaces of ROS 2 Jazzy: the gripper ones only
    (msg/GripperCommand, action/GripperCommand, action/ParallelGripperCommand), the actions that
    MoveIt's gripper controllers and ros2_control's gripper action controllers speak. The rest
    of upstream control_msgs (trajectories, controller states, ...) is left out: gripper_sim
    does not use it, and each interface left out is compile time saved in every new virtual
    environment. Kept in gripper_sim so that a virtual environment built from PyPI wheels, where
    control_msgs is not available, has these types. The field definitions are those of upstream
    control_msgs 5.8.0, so the type hashes equal those of a Jazzy install; the comments are
    gripper_sim's own. scripts/setup.sh builds this package into .venv. On a standard Jazzy
    install the full control_msgs comes from the distribution and this copy is not built
    (COLCON_IGNORE).
  </description>
  <maintainer email="dev@gripper-sim.example.org">gripper_sim developers</maintainer>
  <license>BSD-3-Clause</license>
  <url type="repository">https://github.com/ros-controls/control_msgs</url>
  <author>Stuart Glaser</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
