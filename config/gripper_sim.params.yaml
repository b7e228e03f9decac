# ROS 2 parameters of sim_node (node gripper_sim) and grasp_controller: the paper's
# reference inputs (Table 2, L_r = 0.75, E = 0.02 S) in SI units (m, rad, rad/s, N m, kg,
# s), the same values as config/reference.yaml and gripper_sim.model.params.GraspInputs().
# Both nodes load this file, so their inputs agree:
#   python -m gripper_sim.ros.sim_node --ros-args --params-file config/gripper_sim.params.yaml
#   python -m gripper_sim.ros.grasp_controller --ros-args --params-file config/gripper_sim.params.yaml
# ROS parameters cannot be null: F_r = 0.0 means "use T_A..T_D", mass = 0.0 means
# "rho pi R^2 H". Angles are written to full double precision (pi = 3.141592653589793).
# Command-line `-p name:=value` after --params-file overrides a value of this file.
/**:
  ros__parameters:
    # hand
    P: 0.08                       # m, palm width
    P_O: 0.008                    # m, palm offset
    L_L: 0.12                     # m, lower link lengths
    L_U: 0.04                     # m, upper link lengths
    E_1: 0.008                    # m, finger 1 half thickness
    E_2: 0.008                    # m, finger 2 half thickness
    alpha_A_i: 0.0                # rad, link A initial angle (from +x, closing increases)
    alpha_B_i: 3.141592653589793  # rad, link B initial angle (from +x, closing decreases)
    alpha_C_i: 0.0                # rad, link C initial angle (relative to link A)
    alpha_D_i: 0.0                # rad, link D initial angle (relative to link B)
    q_max_lower: 3.141592653589793  # rad, travel limit of the lower joints
    q_max_upper: 3.141592653589793  # rad, travel limit of the upper joints
    omega_A: 1.0                  # rad/s, joint closing speeds
    omega_B: 1.0
    omega_C: 1.0
    omega_D: 1.0
    F_r: 0.4                      # torque limit factor: T = F_r m g S (Eq. 19); 0.0: T_A..T_D
    torque_reference: S           # S as in Eq. 19; P gives Table 2's F_r m g P
    T_A: 0.5                      # N m, used only when F_r is 0.0
    T_B: 0.5
    T_C: 0.5
    T_D: 0.5
    # object
    R: 0.04                       # m, object radius
    H: 0.0254                     # m, object height
    rho: 2700.0                   # kg/m^3, object density
    mass: 0.0                     # kg; 0.0: rho pi R^2 H
    x_i: 0.0                      # m, initial object centre (frame palm)
    y_i: 0.12                     # m
    # friction
    mu_L: 0.45                    # object-link (and object-palm), static
    mu_S: 0.31                    # object-surface, static
    dynamic_factor: 0.75          # dynamic = 0.75 * static, for mu_L and mu_S
    # simulation
    g: 9.81                       # m/s^2
    dt: 0.001                     # s, time step (sim_node steps at 1/dt Hz of sim time)
    t_max: 10.0                   # s, time cap of one trial
    first_contact: impulse        # impulse | paper
    # options (docs/MODEL.md, Options)
    end_shape_lower: round        # links A, B: round (capsules) | square (flat-ended bars)
    end_shape_upper: round        # links C, D: round | square
    finger_interference: "off"    # off | on: the links of the two fingers collide
    # sim_node only (grasp_controller ignores them). Kept in the /** section: a
    # node-named section would take precedence over `-p` overrides on the command line.
    mode: realtime                # realtime | lockstep
    real_time_factor: 1.0         # realtime: sim seconds per wall second
    marker_rate: 30.0             # Hz of sim time for /hand/markers (0.0: off)
    step_count: 1                 # ticks per ~/step call while paused
    contact_topics: touching      # /contact/<body>/wrench, /point: touching | all | none
    publish_every: 1              # /clock, /object/*, /contact/*, markers every N-th tick
    realtime_priority: 50         # SCHED_FIFO of the real-time thread (0: normal scheduling)
    timing_log: ""                # .npz file for the real-time tick times ("" = none)
