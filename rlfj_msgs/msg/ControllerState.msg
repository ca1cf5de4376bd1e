# Internal state of the robust controller for one sample, named after the paper.
# Field names are lower case because rosidl allows only [a-z][a-z0-9_]*: e_l is the paper's e_L,
# rho_l its rho_L. header.stamp is the stamp of the state it was computed from.
std_msgs/Header header

# Control law in use: "robust" (3.15)-(3.17).
string law
string[] joint_names

# Desired link trajectory and its first derivative [rad], [rad/s].
float64[] q_d
float64[] dq_d
# Link position error e_L = q_d - q (3.1) [rad] and its derivative de_L [rad/s].
float64[] e_l
float64[] de_l
# Filtered tracking error r_L = alpha e_L + de_L (3.2) [rad/s].
float64[] r_l
# Embedded link-torque control u_L (3.15) [rad of windup: z_i tracks u_L/2].
float64[] u_l
# Windup perturbations eta_i = u_L/2 - z_i (3.7) [rad].
float64[] eta_1
float64[] eta_2
# Embedded windup-rate controls u_eta_i (3.15) [rad/s].
float64[] u_eta_1
float64[] u_eta_2
# Rate perturbations Pi_i = u_eta_i - dz_i (3.11) [rad/s].
float64[] pi_1
float64[] pi_2
# Actuator torque commands u_mi (3.15) [N m].
float64[] u_m1
float64[] u_m2

# Bounding functions (3.18) evaluated at this sample.
float64 rho_l
float64 rho_eta_1
float64 rho_eta_2
float64 rho_pi_1
float64 rho_pi_2
# gamma_2 (3.16) and ||x||, x = [r_L, eta_1, eta_2, Pi_1, Pi_2] (3.15).
float64 gamma_2
float64 x_norm
