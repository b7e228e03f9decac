<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <!-- The upstream release whose interface definitions these are (ros2/geometry2, jazzy). -->
  <version>0.36.4</version>
  <description>
    The tf2_msgs interfaces of ROS 2 Jazzy (TFMessage, TF2Error, FrameGraph, LookupTransform),
    kept in gripper_sim so that a virtual environment built from PyPI wheels, where tf2_msgs is
    not available, can publish /tf and /tf_static. The field definitions are those of upstream
    tf2_msgs 0.36.4, so the type hashes equal those of a Jazzy install; the comments are
    gripper_sim's own. scripts/setup.sh builds this package into .venv. On a standard Jazzy
    install tf2_msgs comes from the distribution and this copy is not built (COLCON_IGNORE).
  </description>
  <maintainer email="dev@gripper-sim.example.org">gripper_sim developers</maintainer>
  <license>BSD</license>
  <url type="repository">https://github.com/ros2/geometry2</url>
  <author>Eitan Marder-Eppstein</author>
  <author>Tully Foote</author>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
