# A 2-link planar arm (issue 3): two revolute joints in a vertical plane, point masses at the
# link tips (full M(q), V_m(q, dq), G(q), rlfj_control.core.model.TwoLink), two actuators per
# joint as in the paper, the (5.1) actuator values on every joint, (5.3) disturbances on every
# joint and actuator. Trajectory: both joints move, q_d1 = pi/2 + 0.5 sin t (about the
# horizontal), q_d2 = 0.5 sin 1.5 t (elbow). Controller as config/tuned.yaml, gains rescaled
# for gamma_2 (3.16), which grows with m_U of the arm; link level re-tuned for the arm's light
# inertia direction (issue 3, period-2 chatter at the torque limit). Figures:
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
    command_limit_Nm: [50.0, 50.0]  # the actuators' rating: commands clipped to it (the plant's limit)
    # Link level. The arm's M(q) has a light direction (lambda_min 0.113 kg m^2, ~(0.28, -0.96),
    # mostly joint 2) 25 x lighter than its heavy one (2.83): with the scalar link slope S_L =
    # (k_L gamma_2 + 2 s_L) / k_bar_TL the r_L loop runs at 1/2 S_L lambda_max(M^-1 K_bar_T),
    # and the computed derivatives pass that rate on to the rotor velocities (the common mode
    # of a joint's two rotors along the light direction). k_L = 39 with the cap of 50 gave
    # S_L ~ 25: 2240 /s, a discrete eigenvalue of the 1 kHz loop at -0.96 (k_pi 10) to -1.05
    # (k_pi 28), the period-2 chatter. S_L ~ 5.1 here: 450 /s (lambda dt 0.45), rotor mode
    # (lambda_L + lambda_eta + lambda_pi) dt 0.67, eigenvalues along the run >= +0.38.
    # alpha restores the stiffness 1/2 K_bar_1 S_L alpha ~ 6.4e3 N m/rad that carries the
    # missing half of joint 1's load (~9.3 N m) after both actuators 2 fail: 1.5e-3 rad static,
    # 2.3e-3 measured over [4, 10] s (the free rotor 2 still swinging).
    # Check: python -m rlfj_control.core.sampled config/two_link.yaml (no 'nominal' warning).
    alpha_per_s: 250.0             # link stiffness after a failure: 1/2 K_bar_1 S_L alpha
    k_L: 5.0                       # link loop 450 /s in M's light direction (lambda dt 0.45)
    k_eta: [14.0, 14.0]            # 40 x 0.354
    k_pi: [28.0, 28.0]
    eps_L: 12.0                    # slopes 2 rho_L^2 / eps_L etc. realisable at 1 kHz
    eps_eta: [0.1, 0.1]
    eps_pi: [4.0, 4.0]
    robust_slope_max: [15.0, 50.0, 50.0]   # link cap 15: s_L 13.6 along the trajectory
    smooth_norms: true             # required by 'model' (Remark 3.5)
    sigma: 1.0                     # smooth |.| of rho_L: 1e-2 gave 3 ms kinks where a = ddq_d +
                                   # alpha de_L crosses 0, spikes of ~100 N m through u_L_ddot
    uncertainty: 0.5               # +/-50 % on every parameter of uncertain_parameters
                                   # (default: all eight, link mass and length, J_i, B_i, K_i)
    T_L_bound_Nm: 0.1
    T_m_bound_Nm: 0.1
    qd_amplitude_rad: [0.5, 0.5]
    qd_frequency_rad_s: [1.0, 1.5]
    qd_offset_rad: [1.5707963267948966, 0.0]

fault_injector:
  ros__parameters:
    schedule: ''
