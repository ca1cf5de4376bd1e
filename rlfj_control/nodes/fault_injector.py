"""Fault injector node: fails and restores actuators on service calls or on a schedule.

Services (rlfj_msgs/srv/ActuatorFault):
- /fail_actuator: actuator 1 or 2 of a joint loses power (zero torque, the rotor turns freely),
  the paper's Section V failure, from simulated time ``at_time_s`` (0: the next sample);
- /restore_actuator: gives it back.
Each accepted call is published as a request on /fault_requests (transient local, so a plant
that starts later still gets it); the plant announces the event on /fault_events when it takes
effect. The ``schedule`` parameter requests faults at start-up, e.g. 'fail joint1 2 3.0'.
"""
from __future__ import annotations

import sys

from rclpy.node import Node

from rlfj_control.core.params import FAULT_INJECTOR_PARAMS, ParameterError
from rlfj_control.core.timebase import set_stamp, to_ns
from rlfj_control.nodes import wire
from rlfj_control.nodes.common import EVENT_QOS, CountedPublisher, declare_parameters, spin_node
from rlfj_msgs.msg import FaultEvent
from rlfj_msgs.srv import ActuatorFault


def parse_schedule_entry(text: str, joints) -> tuple[bool, str, int, float]:
    """'fail JOINT ACTUATOR AT_S' or 'restore JOINT ACTUATOR AT_S' -> (fail, joint, actuator, t)."""
    words = text.split()
    try:
        verb, joint, actuator, at = words
        actuator, at = int(actuator), float(at)
    except ValueError:
        raise ParameterError(f"parameter 'schedule': entry {text!r} is not "
                             "'fail|restore JOINT ACTUATOR AT_S'") from None
    if verb not in ('fail', 'restore'):
        raise ParameterError(f"parameter 'schedule': entry {text!r} must start with fail or "
                             'restore')
    problem = request_problem(joint, actuator, joints)
    if problem:
        raise ParameterError(f"parameter 'schedule': entry {text!r}: {problem}")
    return verb == 'fail', joint, actuator, at


def request_problem(joint: str, actuator: int, joints) -> str:
    """Why a (joint, actuator) cannot be faulted, or '' when it can."""
    if joint not in joints:
        return f"unknown joint {joint!r} (joints: {', '.join(joints)})"
    if actuator not in (1, 2):
        return f'unknown actuator {actuator} (each joint has actuators 1 and 2)'
    return ''


def both_failed_notes(fail: bool, key: tuple[str, int], failed: set, requested: dict) -> list[str]:
    """What a fail/restore request of ``key`` = (joint, actuator) means, given the actuators
    announced failed (``failed``) and the latest request of each (``requested``)."""
    joint, actuator = key
    down = key in failed or requested.get(key, False)
    notes = []
    if fail and down:
        notes.append('it is already failed or requested to fail: no change')
    if not fail and key not in failed:
        notes.append('it is not failed')
    other = (joint, 3 - actuator)
    if fail and (other in failed or requested.get(other, False)):
        notes.append(f'actuator {other[1]} is failed too: BOTH actuators of {joint} failed, '
                     'the joint will have no torque')
    return notes


class FaultInjectorNode(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__('fault_injector')
        p = declare_parameters(self, FAULT_INJECTOR_PARAMS)
        self.joints = list(p['joints'])
        schedule = [parse_schedule_entry(e, self.joints) for e in p['schedule'].split(';')
                    if e.strip()]
        self.failed: set[tuple[str, int]] = set()      # as announced on /fault_events
        self.requested: dict[tuple[str, int], bool] = {}   # the latest request: fail?
        self.pub = CountedPublisher(self, FaultEvent, wire.FAULT_REQUESTS, EVENT_QOS)
        self.create_subscription(FaultEvent, wire.FAULT_EVENTS, self.on_event, EVENT_QOS)
        self.create_service(ActuatorFault, '/fail_actuator',
                            lambda req, res: self.on_call(req, res, True))
        self.create_service(ActuatorFault, '/restore_actuator',
                            lambda req, res: self.on_call(req, res, False))
        for fail, joint, actuator, at in schedule:
            self.request(fail, joint, actuator, at, 'schedule')
        self.get_logger().info(f'ready: /fail_actuator, /restore_actuator for joints '
                               f'{self.joints}; {len(schedule)} scheduled fault(s)')

    def request(self, fail: bool, joint: str, actuator: int, at: float, source: str) -> None:
        msg = FaultEvent()
        set_stamp(msg.header.stamp, to_ns(max(at, 0.0)))
        msg.joint, msg.actuator, msg.source = joint, actuator, source
        msg.kind = FaultEvent.FAILED if fail else FaultEvent.RESTORED
        self.pub.publish(msg)
        self.requested[(joint, actuator)] = fail
        when = f't = {at:.3f} s' if at > 0 else 'the next sample'
        self.get_logger().info(f"{'fail' if fail else 'restore'} {joint} actuator {actuator} "
                               f'requested for {when} ({source})')

    def on_call(self, req, res, fail: bool):
        problem = request_problem(req.joint, req.actuator, self.joints)
        if problem:
            res.success, res.message = False, problem
            self.get_logger().warn(f"refused {'fail' if fail else 'restore'}: {problem}")
            return res
        key = (req.joint, req.actuator)
        notes = both_failed_notes(fail, key, self.failed, self.requested)
        self.request(fail, req.joint, req.actuator, req.at_time_s, 'service')
        if any('BOTH' in n for n in notes):
            self.get_logger().error(f'{req.joint}: both actuators failed or requested to fail: '
                                    'the joint will have no torque')
        res.success = True
        res.message = (f"{'failure' if fail else 'restore'} of {req.joint} actuator "
                       f'{req.actuator} requested' + (f" ({'; '.join(notes)})" if notes else ''))
        return res

    def on_event(self, msg: FaultEvent) -> None:
        key = (msg.joint, msg.actuator)
        if msg.kind == FaultEvent.FAILED:
            self.failed.add(key)
        else:
            self.failed.discard(key)


def main(args=None) -> int:
    return spin_node(FaultInjectorNode, args)


if __name__ == '__main__':
    sys.exit(main())
