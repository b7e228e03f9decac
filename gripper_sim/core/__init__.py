"""The physics core: compiled (numba) kernels over flat float64 arrays, no rclpy.

Every consumer (single trial, grid engine, ROS sim node, controller) steps the same
functions: `step.step` advances the hand and the disk by one time step, `drive.update`
is the triggered drive, `grasp_checks` classifies a grasp, `trial` loops them.
"""
