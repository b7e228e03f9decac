"""Pictures: the hand and a trial (`plots`), SGR maps and sweep curves (`maps`), grasp
animations (`animate`). No rclpy."""
