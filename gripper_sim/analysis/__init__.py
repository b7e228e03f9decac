"""Design answers from many trials: the successful grasp range (`sgr`), parameter sweeps
(`sweep`), optima (`optimize`) and the paper's design study (`reproduce`). No rclpy."""
