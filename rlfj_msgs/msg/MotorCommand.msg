# Torque commands of both actuators of every joint: u_m1 and u_m2 of (3.15).
# header.stamp is the stamp of the state (joint_states / motor_states) this pair answers,
# so a consumer can tell which sample each command belongs to.
std_msgs/Header header

# Joint names, in the order of the arrays below.
string[] joint_names

# Actuator 1 (primary) torque command per joint [N m].
float64[] u_m1
# Actuator 2 (secondary) torque command per joint [N m].
float64[] u_m2
