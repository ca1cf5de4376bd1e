# A 2-link planar arm (issue 3): two revolute joints in a vertical plane, point masses at the
# link tips (full M(q), V_m(q, dq), G(q), rlfj_control.core.model.TwoLink), two actuators per
# joint as in the paper, the (5.1) actuator values on every joint, (5.3) disturbances on every
# joint and actuator. Trajectory: both joints move, q_d1 = pi/2 + 0.5 sin t (about the
# horizontal), q_d2 = 0.5 sin 1.5 t (elbow). Controller as config/tuned.yaml, gains rescaled
# for gamma_2 (3.16), which grows with m_U of the arm. Figures:
# python -m rlfj_sim.check_issue3 --only two_link.
/**:
  ros__parameters:
    # The model (2.1)-(2.3) with the values of (5.1): the plant's truth and the controller's
    # nominal model. Friction is neglected, as in the paper.
    joints: [joint1, joint2]
    model: two_link
    link_mass_kg: [1.0, 0.5]
    link_length_m: [1.0, 0.8]
    gravity_mps2: 9.8
    gravity_convention: sin        # q = 0 hanging down
    J1_kgm2: [1.0, 1.0]
    J2_kgm2: [1.0, 1.0]
    B1_Nms_per_rad: [1.0, 1.0]
    B2_Nms_per_rad: [1.0, 1.0]
    K1_Nm_per_rad: [10.0, 10.0]
    K2_Nm_per_rad: [10.0, 10.0]
    gear_ratio_1: [1.0, 1.0]
    gear_ratio_2: [1.0, 1.0]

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
    q0_rad: [1.5707963267948966, 0.0]   # e_L(0) = 0
    dq0_rad_s: [0.5, 0.75]               # de_L(0) = 0

controller:
  ros__parameters:
    law: robust
    pd_kp: [400.0, 400.0]          # baseline gains (law: pd_gravity)
    pd_kd: [40.0, 40.0]
    derivative_mode: model         # u_L_dot, u_eta_dot from measured states + (3.42)
    startup_s: 1.0                 # start-up reference: windup built up over the first second
    rate_hz: 1000.0
    alpha_per_s: 25.0              # link stiffness after a failure: 1/2 K_bar_1 S_L alpha
    k_L: 39.0                      # 110 x 1.6875 / 4.77: the same rates as tuned.yaml
    k_eta: [14.0, 14.0]            # 40 x 0.354
    k_pi: [28.0, 28.0]
    eps_L: 12.0                    # slopes 2 rho_L^2 / eps_L etc. realisable at 1 kHz
    eps_eta: [0.1, 0.1]
    eps_pi: [4.0, 4.0]
    robust_slope_max: [50.0, 50.0, 50.0]
    smooth_norms: true             # required by 'model' (Remark 3.5)
    sigma: 1.0e-2
    uncertainty: 0.5               # +/-50 % on every uncertain parameter
    T_L_bound_Nm: 0.1
    T_m_bound_Nm: 0.1
    qd_amplitude_rad: [0.5, 0.5]
    qd_frequency_rad_s: [1.0, 1.5]
    qd_offset_rad: [1.5707963267948966, 0.0]

fault_injector:
  ros__parameters:
    schedule: ''
