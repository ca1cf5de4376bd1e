# An actuator fault event: an actuator failing (power loss: zero torque, the rotor turns
# freely, the paper's Section V case) or being restored.
# header.stamp is the simulated (or robot) time at which the event takes effect;
# on a request with no time set it is zero and the plant applies it at its next step.
std_msgs/Header header

uint8 FAILED = 1
uint8 RESTORED = 2

# Joint name, as in joint_states.
string joint
# Actuator of that joint: 1 (primary) or 2 (secondary).
uint8 actuator
# FAILED or RESTORED.
uint8 kind
# Who caused it: "service", "schedule", ...
string source
