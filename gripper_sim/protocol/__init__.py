"""The node protocol without rclpy: topic names and message types, the CDR packers of
the per-tick messages (`cdr`, `messages`, `ticks`), the scene (`scene`), the grasp
inputs as parameter values (`parameters`) and the recorders' flow control
(`recorder_gate`)."""
