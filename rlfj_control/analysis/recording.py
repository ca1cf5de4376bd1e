"""A recorded run as the arrays the analysis needs, from a bag (and optionally a params file).

Only the documented topics are required: /joint_states, /motor_states, /motor_commands.
e_L and de_L come from /controller_state when the bag has it, else from the desired
trajectory (5.2) of the params file's controller section and the measured q, dq (so a bag from
a robot running another controller can be analysed). The fault time is the first FAILED on
/fault_events, else the one given. Every problem raises :class:`AnalysisError` (a BagError)
with a one-line message naming it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rlfj_control.bag.reader import FAILED, BagData, BagError, read_bag
from rlfj_control.core.config import node_params, read_params_file
from rlfj_control.core.law import trajectory_from_params
from rlfj_control.core.metrics import run_metrics
from rlfj_control.nodes.wire import (CONTROLLER_STATE, JOINT_STATES, MOTOR_COMMANDS,
                                     MOTOR_STATES, motor_names)

REQUIRED_TOPICS = (JOINT_STATES, MOTOR_STATES, MOTOR_COMMANDS)


class AnalysisError(BagError):
    """A bag or params file the analysis cannot use; the message is one line naming why."""


@dataclass
class Params:
    """A params file's sections the analysis uses: controller (always), plant (or None)."""

    path: Path
    controller: dict[str, Any]
    plant: dict[str, Any] | None


def load_params(path: str | Path) -> Params:
    """The controller section (validated) and, if the file has one, the plant section.

    A plant section means a simulation whose true plant is known (the (3.18) check needs it).
    Raises ParameterError naming the file and the problem.
    """
    path = Path(path)
    data = read_params_file(path)
    plant = node_params(path, 'plant') if ('plant' in data or '/plant' in data) else None
    return Params(path, node_params(path, 'controller'), plant)


@dataclass
class Recording:
    """One run: e_L, de_L (N, n) at t; applied torques (M, 2, n) at t_tau; commands (K, 2, n)."""

    path: Path
    label: str
    joints: list[str]
    motors: list[str]
    t: np.ndarray
    e_L: np.ndarray
    de_L: np.ndarray
    e_L_source: str            # '/controller_state' or 'params file trajectory'
    t_tau: np.ndarray
    tau: np.ndarray
    t_cmd: np.ndarray
    u_cmd: np.ndarray
    fault_time: float | None
    data: BagData

    def metrics(self, torque_limit: np.ndarray | None = None) -> dict[str, float]:
        """:func:`rlfj_control.core.metrics.run_metrics` of this run; ``torque_limit`` is per
        actuator (2,) [N m]."""
        n = len(self.joints)
        lim = None if torque_limit is None else np.repeat(np.asarray(torque_limit, float), n)
        return run_metrics(self.t, self.e_L, self.t_tau, self.tau.reshape(len(self.tau), 2 * n),
                           self.u_cmd.reshape(len(self.u_cmd), 2 * n), self.motors,
                           self.fault_time, lim)


def _columns(names: list[str], wanted: list[str], topic: str, path: Path) -> list[int]:
    """Indices of ``wanted`` in ``names``; AnalysisError naming the topic if any is missing."""
    missing = [w for w in wanted if w not in names]
    if missing:
        raise AnalysisError(f'bag {path}: {topic} names {names}, expected {wanted} '
                            f'(missing {", ".join(missing)})')
    return [names.index(w) for w in wanted]


def load_recording(path: str | Path, params: Params | None = None,
                   fault_time: float | None = None, label: str | None = None) -> Recording:
    """Read the bag at ``path`` into a :class:`Recording`.

    With ``params``, the bag's joints must be the params file's ('joints', same names and
    count): otherwise the bag is of another robot and AnalysisError says so.
    """
    path = Path(path)
    data = read_bag(path, require=REQUIRED_TOPICS)
    js, ms, mc, cs = data.joint_states, data.motor_states, data.motor_commands, \
        data.controller_state
    joints = list(js.names)
    if params is not None:
        expected = list(params.controller['joints'])
        if joints != expected:
            raise AnalysisError(
                f'bag {path} is of another robot: {JOINT_STATES} has {len(joints)} joint(s) '
                f'{joints}, the params file {params.path} {len(expected)}: {expected}')
    n = len(joints)
    motors = motor_names(joints)
    idx = _columns(list(ms.names), motors, MOTOR_STATES, path)
    cmd_idx = _columns(list(mc.joint_names), joints, MOTOR_COMMANDS, path)
    tau = ms.effort[:, idx].reshape(len(ms.stamp), 2, n)
    u_cmd = np.stack((mc.u_m1[:, cmd_idx], mc.u_m2[:, cmd_idx]), axis=1)
    if data.counts.get(CONTROLLER_STATE):
        c_idx = _columns(list(cs.joint_names), joints, CONTROLLER_STATE, path)
        t, e_L, de_L = cs.stamp, cs.e_L[:, c_idx], cs.de_L[:, c_idx]
        source = CONTROLLER_STATE
    elif params is not None:
        q_d, dq_d, _, _ = trajectory_from_params(params.controller)(js.stamp[:, None])
        t, e_L, de_L = js.stamp, q_d - js.position, dq_d - js.velocity
        source = f'params file {params.path} trajectory'
    else:
        raise AnalysisError(f'bag {path} has no topic {CONTROLLER_STATE}: give --params-file '
                            'for the desired trajectory to compute e_L from /joint_states')
    failures = [f.stamp_s for f in data.fault_events if f.kind == FAILED]
    if failures:
        fault_time = min(failures)
    return Recording(path, label or path.name, joints, motors, t, e_L, de_L, source,
                     ms.stamp, tau, mc.stamp, u_cmd, fault_time, data)


def torque_limit(params: Params | None, given: Any = None) -> np.ndarray | None:
    """The torque limit per actuator [N m]: ``given`` (2 numbers), else the plant section's."""
    if given is not None:
        return np.asarray(given, dtype=float)
    if params is not None and params.plant is not None:
        return np.asarray(params.plant['torque_limit_Nm'], dtype=float)
    return None
