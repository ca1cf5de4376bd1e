"""Robust controller node: one command pair per state sample, (3.15)-(3.17).

Subscribes /joint_states (links) and /motor_states (both rotors of every joint); when both
samples with the same stamp have arrived, runs one step of the law and publishes
/motor_commands (u_m1, u_m2 per joint, stamped with the sample's stamp) and
/controller_state (e_L, r_L, eta_i, Pi_i, u_L, the rho's, ||x||). Parameters: README,
"Parameters"; a valid run-time change takes effect at the next sample, never inside one.
"""
from __future__ import annotations

import sys
from typing import Any

import numpy as np
from rclpy.node import Node

from rlfj_control.core.law import LawOutput, RobustLaw
from rlfj_control.core.params import CONTROLLER_PARAMS
from rlfj_control.core.timebase import from_ns, set_stamp, stamp_ns
from rlfj_control.nodes import wire
from rlfj_control.nodes.common import STREAM_QOS, declare_parameters, spin_node
from rlfj_msgs.msg import ControllerState, MotorCommand

MAX_UNPAIRED = 100   # samples kept while waiting for the other half of a snapshot


class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__('controller')
        self._new_params: dict[str, Any] | None = None
        self.configure(declare_parameters(self, CONTROLLER_PARAMS, on_change=self.stage))
        self.rejected = 0
        self.samples = 0
        self.received = 0
        self.non_finite = 0
        self._links: dict[int, tuple] = {}
        self._motors: dict[int, tuple] = {}
        self._last: tuple[int, MotorCommand, ControllerState] | None = None
        self.pub_cmd = self.create_publisher(MotorCommand, wire.MOTOR_COMMANDS, STREAM_QOS)
        self.pub_state = self.create_publisher(ControllerState, wire.CONTROLLER_STATE, STREAM_QOS)
        self.create_subscription(wire.JointState, wire.JOINT_STATES, self.on_links, STREAM_QOS)
        self.create_subscription(wire.JointState, wire.MOTOR_STATES, self.on_motors, STREAM_QOS)
        p = self.params
        self.get_logger().info(
            f"law {p['law']} ({p['derivative_mode']} derivatives), joints {self.joints}, "
            f"k_L {p['k_L']}, k_eta {p['k_eta']}, k_pi {p['k_pi']}, alpha {p['alpha_per_s']} 1/s")

    def configure(self, p: dict[str, Any]) -> None:
        self.params = p
        self.joints = list(p['joints'])
        self.motors = wire.motor_names(self.joints)
        self.law = RobustLaw.from_params(p)

    def stage(self, p: dict[str, Any]) -> None:
        """A validated run-time change: applied before the next sample."""
        self._new_params = p

    # --- input ---------------------------------------------------------------------------
    def _reject(self, exc: Exception) -> None:
        self.rejected += 1
        self.get_logger().warn(f'rejected: {exc} ({self.rejected} so far)',
                               throttle_duration_sec=1.0)

    def on_links(self, msg: wire.JointState) -> None:
        n = len(self.joints)
        try:
            order = wire.order_of(msg.name, self.joints, wire.JOINT_STATES)
            q = wire.field_array(msg.position, order, n, wire.JOINT_STATES, 'position')
            dq = wire.field_array(msg.velocity, order, n, wire.JOINT_STATES, 'velocity')
        except wire.MessageRejected as exc:
            return self._reject(exc)
        self._arrived(self._links, stamp_ns(msg.header.stamp), (q, dq))

    def on_motors(self, msg: wire.JointState) -> None:
        n = len(self.motors)
        try:
            order = wire.order_of(msg.name, self.motors, wire.MOTOR_STATES)
            qm = wire.field_array(msg.position, order, n, wire.MOTOR_STATES, 'position')
            dqm = wire.field_array(msg.velocity, order, n, wire.MOTOR_STATES, 'velocity')
        except wire.MessageRejected as exc:
            return self._reject(exc)
        half = n // 2
        self._arrived(self._motors, stamp_ns(msg.header.stamp),
                      (qm[:half], dqm[:half], qm[half:], dqm[half:]))

    def drain_counter(self) -> int:
        """State messages received: after Ctrl-C the node answers what is still queued."""
        return self.received

    def _arrived(self, store: dict, ns: int, arrays: tuple) -> None:
        self.received += 1
        store[ns] = arrays
        if ns in self._links and ns in self._motors:
            links, motors = self._links.pop(ns), self._motors.pop(ns)
            for d in (self._links, self._motors):        # older halves will never pair
                for old in [k for k in d if k < ns]:
                    del d[old]
            self.on_sample(ns, links, motors)
        elif len(store) > MAX_UNPAIRED:
            del store[min(store)]

    # --- one sample ------------------------------------------------------------------------
    def on_sample(self, ns: int, links: tuple, motors: tuple) -> None:
        if self._last is not None and self._last[0] == ns:      # the plant re-sent a sample
            self.pub_cmd.publish(self._last[1])
            self.pub_state.publish(self._last[2])
            return
        if self._new_params is not None:
            self.configure(self._new_params)
            self._new_params = None
            self.get_logger().info('new parameters in effect')
        q, dq = links
        out = self.law.step(from_ns(ns), q, dq, *motors)
        if not all(np.all(np.isfinite(u)) for u in out.u_m):
            self.non_finite += 1
            self.get_logger().error(f'the law gave a non-finite command at {wire.seconds_text(ns)}:'
                                    ' commanding zero torque', throttle_duration_sec=1.0)
            out.u_m = (np.zeros(len(self.joints)), np.zeros(len(self.joints)))
        cmd = MotorCommand()
        set_stamp(cmd.header.stamp, ns)
        cmd.joint_names = self.joints
        cmd.u_m1 = out.u_m[0].tolist()
        cmd.u_m2 = out.u_m[1].tolist()
        state = self.state_message(cmd.header, out)
        self.pub_cmd.publish(cmd)
        self.pub_state.publish(state)
        self._last = (ns, cmd, state)
        self.samples += 1

    def close(self) -> None:
        """Called by spin_node at exit: the counts a user (and the tests) compare with the bag."""
        self.get_logger().info(f'answered {self.samples} sample(s); rejected {self.rejected} '
                               f'message(s); {self.non_finite} non-finite command(s) replaced')

    def state_message(self, header, out: LawOutput) -> ControllerState:
        s = ControllerState()
        s.header = header
        s.law = self.params['law']
        s.joint_names = self.joints
        for name in ('q_d', 'dq_d', 'e_L', 'de_L', 'r_L', 'u_L'):
            setattr(s, name.lower(), np.asarray(getattr(out, name)).tolist())
        for i in (0, 1):
            setattr(s, f'eta_{i + 1}', out.eta[i].tolist())
            setattr(s, f'u_eta_{i + 1}', out.u_eta[i].tolist())
            setattr(s, f'pi_{i + 1}', out.Pi[i].tolist())
            setattr(s, f'u_m{i + 1}', out.u_m[i].tolist())
            setattr(s, f'rho_eta_{i + 1}', float(out.rho_eta[i]))
            setattr(s, f'rho_pi_{i + 1}', float(out.rho_pi[i]))
        s.rho_l = float(out.rho_L)
        s.gamma_2 = float(out.gamma_2)
        s.x_norm = float(out.x_norm)
        return s


def main(args=None) -> int:
    return spin_node(ControllerNode, args)


if __name__ == '__main__':
    sys.exit(main())
