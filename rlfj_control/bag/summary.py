"""The scenario figures of a recorded run, from its bag (used by bringup)."""
from __future__ import annotations

from pathlib import Path

from rlfj_control.core.metrics import scenario_summary
from rlfj_control.nodes.wire import CONTROLLER_STATE, MOTOR_STATES, motor_names

from .reader import FAILED, read_bag


def bag_summary(path: str | Path) -> dict[str, float]:
    """max |e_L| before and after the first actuator failure, RMS applied torque per actuator."""
    data = read_bag(path, require=(CONTROLLER_STATE, MOTOR_STATES))
    failures = [f.stamp_s for f in data.fault_events if f.kind == FAILED]
    cs, ms = data.controller_state, data.motor_states
    names = motor_names(cs.joint_names)
    n = len(cs.joint_names)
    idx = [ms.names.index(m) for m in names]
    return scenario_summary(cs.stamp, cs.e_L, ms.effort[:, idx[:n]], ms.effort[:, idx[n:]],
                            min(failures, default=None))
