"""Translation between messages and the core's numpy arrays, shared by every node.

Topic names, motor naming and the checks a received message must pass live here once.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from sensor_msgs.msg import JointState

from rlfj_control.core.timebase import set_stamp

JOINT_STATES = '/joint_states'
MOTOR_STATES = '/motor_states'
MOTOR_COMMANDS = '/motor_commands'
CONTROLLER_STATE = '/controller_state'
FAULT_REQUESTS = '/fault_requests'
FAULT_EVENTS = '/fault_events'
CLOCK = '/clock'


def motor_names(joints: Sequence[str]) -> list[str]:
    """Names in /motor_states: '<joint>_motor1' for every joint, then '<joint>_motor2'."""
    return [f'{j}_motor{i}' for i in (1, 2) for j in joints]


def joint_state(ns: int, names: Sequence[str], position, velocity, effort) -> JointState:
    """A JointState stamped ns nanoseconds, arrays in the order of names."""
    msg = JointState()
    set_stamp(msg.header.stamp, ns)
    msg.name = list(names)
    msg.position = np.asarray(position, dtype=float).tolist()
    msg.velocity = np.asarray(velocity, dtype=float).tolist()
    msg.effort = np.asarray(effort, dtype=float).tolist()
    return msg


class MessageRejected(ValueError):
    """A received message is unusable; the text names the topic and what was wrong.

    ``reason`` is one of 'names', 'length', 'non_finite' (the counters on /diagnostics).
    """

    def __init__(self, text: str, reason: str = 'invalid') -> None:
        super().__init__(text)
        self.reason = reason


def order_of(names: Sequence[str], expected: Sequence[str], topic: str) -> list[int] | None:
    """Index map from a message's names to the expected order (None: already in order)."""
    names = list(names)
    if names == list(expected):
        return None
    if sorted(names) != sorted(expected) or len(set(names)) != len(names):
        raise MessageRejected(f'{topic}: names {names} do not match the configured '
                              f'{list(expected)}', 'names')
    return [names.index(e) for e in expected]


def field_array(values, order: list[int] | None, size: int, topic: str, field: str) -> np.ndarray:
    """One float field of a message as an array in the expected order; finite, right length."""
    a = np.asarray(values, dtype=float)
    if a.shape != (size,):
        raise MessageRejected(f'{topic}: {field} has {a.size} entries, expected {size}', 'length')
    if not all(map(math.isfinite, a.tolist())):     # 0.3 us for a few entries; np.all: 5 us
        raise MessageRejected(f'{topic}: {field} has a non-finite value', 'non_finite')
    return a if order is None else a[order]


def seconds_text(ns: int) -> str:
    """Nanoseconds as a short seconds string for logs."""
    return f'{ns / 1e9:.3f} s'
