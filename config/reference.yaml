# The paper's reference inputs (Table 2, with L_r = 0.75 and E = 0.02 S), in the paper's
# user units: lengths in mm, angles in degrees. Every other unit is SI and given per line.
# Load with `gripper_sim.model.params.load_inputs("config/reference.yaml")`; the result equals
# `GraspInputs()`.
units: paper

hand:
  P: 80.0            # mm, palm width
  P_O: 8.0           # mm, palm offset
  L_L: 120.0         # mm, lower link lengths
  L_U: 40.0          # mm, upper link lengths
  E_1: 8.0           # mm, finger 1 half thickness
  E_2: 8.0           # mm, finger 2 half thickness
  alpha_A_i: 0.0     # deg, link A initial angle (from +x, closing increases)
  alpha_B_i: 180.0   # deg, link B initial angle (from +x, closing decreases)
  alpha_C_i: 0.0     # deg, link C initial angle (relative to link A)
  alpha_D_i: 0.0     # deg, link D initial angle (relative to link B)
  q_max_lower: 180.0 # deg, travel limit of the lower joints (closing coordinate)
  q_max_upper: 180.0 # deg, travel limit of the upper joints
  omega_A: 1.0       # rad/s, joint speed omega (overrides Omega_1, Omega_2, G_L, G_U)
  omega_B: 1.0       # rad/s
  omega_C: 1.0       # rad/s
  omega_D: 1.0       # rad/s
  F_r: 0.4           # joint torque limit factor: T_A = T_B = T_C = T_D = F_r m g S (Eq. 19)
  torque_reference: S  # S as in Eq. 19; P gives Table 2's F_r m g P
  T_A: 0.5           # N m, used only when F_r is null
  T_B: 0.5           # N m
  T_C: 0.5           # N m
  T_D: 0.5           # N m

object:
  R: 40.0            # mm, object radius
  H: 25.4            # mm, object height
  rho: 2700.0        # kg/m^3, object material density
  mass: null         # kg; null: rho * pi R^2 H
  x_i: 0.0           # mm, initial object centre (palm frame)
  y_i: 120.0         # mm

friction:
  mu_L: 0.45           # object-link (and object-palm) static friction coefficient
  mu_S: 0.31           # object-surface static friction coefficient
  dynamic_factor: 0.75 # dynamic coefficient = 0.75 * static, for mu_L and mu_S

simulation:
  g: 9.81            # m/s^2
  dt: 0.001          # s, integration time increment
  t_max: 10.0        # s, time cap of one trial
  first_contact: impulse  # impulse | paper (first-contact velocities, MODEL-NOTES item 2)
  # options (docs/MODEL.md, Options; the defaults are the paper's study)
  end_shape_lower: round      # links A, B: round (capsules) | square (flat-ended bars)
  end_shape_upper: round      # links C, D: round | square
  finger_interference: "off"  # off | on: the links of the two fingers collide
