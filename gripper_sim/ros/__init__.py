"""The ROS 2 adapters: the nodes (`sim_node`, `grasp_controller`, `recorder`), the grasp
client (`client`), the ROS sweep (`sweep`). The only package of gripper_sim that imports
rclpy; this __init__ imports nothing, so non-ROS modules may use its pure helpers."""
