"""rosbag2 MCAP bags without rclpy: writing (`writer`, `recording`, `tf_synth`), reading and
recovery (`tools`), a ROS sweep's manifest (`manifest`) and the SGR from bags (`sgr`)."""
