"""The live view: a Foxglove WebSocket server (`server`, speaking the protocol of
`wire`) and the deadline pacing of a real-time loop (`pacing`). No rclpy."""
