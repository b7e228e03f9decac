# A batch of transforms between coordinate frames, as carried on /tf and /tf_static.
geometry_msgs/TransformStamped[] transforms
