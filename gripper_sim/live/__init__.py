"""The live view: a Foxglove WebSocket server (`server`) and the deadline pacing of a
real-time loop (`pacing`). No rclpy."""
