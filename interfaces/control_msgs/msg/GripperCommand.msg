# Where a single-degree-of-freedom gripper should go and how hard it may push.
float64 position    # gripper opening (m, or rad for a rotary gripper)
float64 max_effort  # effort limit while moving (N, or N m)
