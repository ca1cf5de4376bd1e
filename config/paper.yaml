# The paper's Section V scenario: one revolute link, two actuators, (5.1)-(5.3).
# Used unchanged by `ros2 run rlfj_control <node> --ros-args --params-file config/paper.yaml`,
# by the offline simulator and by bringup. Every name, unit and rule: README, "Parameters".
/**:
  ros__parameters:
    # The model (2.1)-(2.3) with the values of (5.1): the plant's truth and the controller's
    # nominal model. Friction is neglected, as in the paper.
    joints: [joint1]
    model: single_link
    link_mass_kg: [1.0]
    link_length_m: [1.0]
    gravity_mps2: 9.8
    gravity_convention: sin        # G(q) = m g L sin q: q_d = pi/2 + sin t swings about horizontal
    J1_kgm2: [1.0]
    J2_kgm2: [1.0]
    B1_Nms_per_rad: [1.0]
    B2_Nms_per_rad: [1.0]
    K1_Nm_per_rad: [10.0]
    K2_Nm_per_rad: [10.0]
    gear_ratio_1: [1.0]
    gear_ratio_2: [1.0]

plant:
  ros__parameters:
    mode: lockstep
    dt_s: 0.001
    substeps: 1
    duration_s: 10.0
    torque_limit_Nm: [50.0, 50.0]
    T_L_amplitude_Nm: 0.1          # (5.3)
    T_L_frequency_rad_s: 10.0
    T_m_amplitude_Nm: 0.1
    T_m_frequency_rad_s: 10.0
    q0_rad: [1.5707963267948966]   # e_L(0) = 0 for q_d(0) = pi/2
    dq0_rad_s: [1.0]               # de_L(0) = 0 for dq_d(0) = 1

controller:
  ros__parameters:
    law: robust
    derivative_mode: zero          # Section V: u_L_dot = u_eta_dot = 0
    rate_hz: 1000.0
    alpha_per_s: 5.0               # not given in the paper
    k_L: 110.0
    k_eta: [5.0, 5.0]
    k_pi: [5.0, 5.0]
    eps_L: 0.01
    eps_eta: [0.1, 0.1]
    eps_pi: [0.1, 0.1]
    smooth_norms: false
    sigma: 1.0e-6
    uncertainty: 0.5               # +/-50 % on every parameter of uncertain_parameters
                                   # (default: all eight, link mass and length, J_i, B_i, K_i)
    T_L_bound_Nm: 0.1
    T_m_bound_Nm: 0.1
    qd_amplitude_rad: [1.0]        # q_d = sin t + pi/2 (5.2)
    qd_frequency_rad_s: [1.0]
    qd_offset_rad: [1.5707963267948966]

fault_injector:
  ros__parameters:
    schedule: ''                   # bringup fails actuator 2 at t = 3 s through /fail_actuator
