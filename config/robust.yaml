# A second configuration that trades nominal margin for robustness over the +/-50 % box
# (issue 3): config/tuned.yaml with derivative_mode 'corrected' (the measured link-acceleration
# residual fed forward at the link level, the start-up planned at the second sample from the
# measured acceleration), a low link-level slope S_L = d u_L / d dq = (k_L gamma_2 + 2 cap_L) /
# k_bar_TL = (3 x 1.6875 + 2 x 0.5) / 10 = 0.61 rad per rad/s (tuned.yaml: 28.6), alpha 40 /s,
# inner gains k_eta 45, k_pi 30 and u_L += k_I_L int e_L dt after the start-up (k_I_L 130 /s),
# and a start-up plan of 1.3 s whose snap profile an LP chose over the box (startup_shape snap,
# the default startup_snap of rlfj_control.tuning.startup_plan). The link gains keep the link
# loop stable over the whole box: with the earlier k_L 5, cap 1, alpha 25, k_I_L 300 the 32
# heaviest-link corners diverged even without any torque limit, now none does; k_eta 45 (was 30)
# removes the 2.1 Hz mode that grew without the limit on the heavy corners with soft springs
# (docs/design.md section 4). The model-recovery anti-windup of anti_windup keeps every run
# bounded, and once its actuator check finds an actuator failed, the other takes its share of
# u_L (3.7) over failure_share_s = 1.5 s. identify_link_length measures the link length from
# the first fall and rebuilds the model and the start-up plan on it (core/length_id.py); on a
# long link (1.25 m and more) the rebuilt model takes a link mass heavier than the box's
# heaviest (length_plan_mass_positions; the bounds stay on the box): the fall cannot measure the
# mass, and the heavy plants need it (243 -> 250 plants).
# load_split travel fits each spring over the start-up (core/motor_fit.py) and then shares the
# load in torques inverse to the springs instead of equal windups: the actuator left after
# either one fails adds the same windup, the load over K_bar_1 + K_bar_2 (equal windups: a soft
# actuator left after a stiff one quadruples its torque; equal torques, load_split torque:
# doubles it, 238 -> 243 plants; equal travel 250 -> 252, with the anti-windup counting no
# deficit of an actuator that breaks its motor equation before it counts as failed).
# check_issue3: 252 of the 276 plants meet every robustness figure (all 20 random) and none
# diverges; the worst plant stays within 0.59 rad (both actuators) and 0.035 rad (after the
# failure: that figure holds on all 276). Without the length measurement 231 (worst 0.48 and 0.60 rad), and without any
# torque limit as well 268 of 276 (the largest command over [1, 10] s 869 N m; regressor_sigma
# removed spikes of 6736 N m).
# Nominal max |e_L| over [1, 10] s is 4.1e-3 rad (the plan's tail, <= 0.01 rad after 1 s) and
# 3.7e-3 rad over [4, 10] s after actuator 2 fails, against tuned.yaml's 1.1e-4 and 2.6e-3.
# Uncertain parameters: all eight of rlfj_control.core.params.UNCERTAIN at +/-50 % (link mass and
# length, J_i, B_i, K_i). Figures: python -m rlfj_sim.check_issue3 --robust-config config/robust.yaml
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
    derivative_mode: corrected     # (3.42) + the measured acceleration residual, fed forward
    startup_s: 1.3                 # start-up reference: windup built up over 1.3 s (|e_s| <= 0.01 rad after 1 s)
    startup_shape: snap            # its a0 part from the LP-designed snap profile (startup_snap default)
    identify_link_length: true     # L from the first fall; model and plan rebuilt on it (length_plan_* defaults)
    length_plan_mass_positions: [1.5, 1.5]  # the rebuilt model's link mass at 1.25, 1.5 m: 1.75 kg, beyond the box
    rate_hz: 1000.0
    command_limit_Nm: [50.0, 50.0]  # the actuators' rating: commands clipped to it (the plant's limit)
    anti_windup: true              # deficits at that limit drive the model-recovery anti-windup
    failure_share_s: 1.5           # a failed actuator's share of u_L (3.7) moves to the other over 1.5 s
    load_split: travel             # springs fitted over the start-up; torques inverse to the springs after it
    alpha_per_s: 40.0              # r_L = alpha e_L + de_L (3.2) [1/s]
    k_L: 3.0                       # link slope S_L = (k_L gamma_2 + 2 x 0.5) / 10 = 0.61 rad per rad/s
    k_eta: [45.0, 45.0]
    k_pi: [30.0, 30.0]
    k_I_L: 130.0                   # u_L += k_I_L int e_L dt after the start-up
    eps_L: 12.0                    # slopes 2 rho_L^2 / eps_L etc. realisable at 1 kHz
    eps_eta: [0.1, 0.1]
    eps_pi: [4.0, 4.0]
    robust_slope_max: [0.5, 50.0, 50.0]
    smooth_norms: true             # required by 'model' (Remark 3.5)
    sigma: 1.0e-2
    regressor_sigma: 1.0           # smooth |Y| of rho_L, (rad/s^2)^2: with sigma's 1e-2 the crossing
                                   # of a = ddq_d + alpha de_L sent 6.7e3 N m spikes (no limit)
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
