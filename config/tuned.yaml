# The paper's Section V scenario, (5.1)-(5.3), with the controller tuned to work at 1 kHz
# (issue 3): the paper's cascade (3.15)-(3.17) with the derivative terms u_L_dot, u_eta_dot
# computed ('model' mode), nominal feedforward at each level, the rho's bounding only the
# residual of the +/-50 % box, robust-term slopes capped for the sample rate, and a start-up
# reference for the plant's zero-windup initial state. Plant and model: exactly paper.yaml.
# Why each number: docs/design.md. Figures: python -m rlfj_sim.check_issue3 --only nominal.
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
    derivative_mode: model         # u_L_dot, u_eta_dot from measured states + (3.42)
    startup_s: 1.0                 # start-up reference: windup built up over the first second
    rate_hz: 1000.0
    command_limit_Nm: [50.0, 50.0]  # the actuators' rating: commands clipped to it (the plant's limit)
    alpha_per_s: 25.0              # link stiffness after a failure: 1/2 K_bar_1 S_L alpha
    k_L: 110.0                     # the paper's
    k_eta: [40.0, 40.0]            # eta loop ~ 70 /s, Pi loop ~ 140 /s: reject (5.3) at 10 rad/s
    k_pi: [80.0, 80.0]
    eps_L: 12.0                    # slopes 2 rho_L^2 / eps_L etc. realisable at 1 kHz
    eps_eta: [0.1, 0.1]
    eps_pi: [4.0, 4.0]
    robust_slope_max: [50.0, 50.0, 50.0]
    smooth_norms: true             # required by 'model' (Remark 3.5)
    sigma: 1.0e-2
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
