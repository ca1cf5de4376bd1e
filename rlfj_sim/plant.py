"""The simulated plant: the model (2.1)-(2.3) under sampled, limited, fault-masked torques.

ROS-free; the plant node, the offline simulator and the batch simulator all drive this class, so
a lockstep ROS run and an offline run apply the same arithmetic in the same order. A batch of
plants is this class with model parameters (..., n) and a state (..., 6 n) (leading batch axes,
see :mod:`rlfj_control.core.model`); one plant is the batch of none.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from rlfj_control.core.model import RLFJModel, initial_state, model_from_params, split_state

from .integrators import rk4_step


@dataclass(frozen=True)
class Disturbances:
    """T_L = a_L sin(w_L t) on every joint, T_mi = a_m sin(w_m t) on every actuator (5.3)."""

    a_L: float
    w_L: float
    a_m: float
    w_m: float

    def __call__(self, t: float, n: int | None):
        """(T_L, T_m1, T_m2) at time t, each one entry per joint [N m]; n None: floats."""
        T_L = self.a_L * math.sin(self.w_L * t)
        T_m = self.a_m * math.sin(self.w_m * t)
        if n is None:
            return T_L, T_m, T_m
        return np.full(n, T_L), np.full(n, T_m), np.full(n, T_m)


@dataclass(frozen=True)
class FaultAction:
    """Actuator ``actuator`` (1 or 2) of joint index ``joint`` fails (or is restored) at t."""

    at_time: float
    joint: int
    actuator: int
    failed: bool
    source: str = ''


class Plant:
    """Fixed-step simulation: step k holds the commands over [k dt, (k + 1) dt] (ZOH).

    Applied torque of actuator i is the command clipped to +/- its limit, and zero while the
    actuator is failed (power loss: no torque, the rotor turns freely under (2.2)-(2.3)).
    ``x0`` (..., 6 n) may carry leading batch axes (a batch of plants stepped at once); faults
    and disturbances are common to the batch.
    """

    def __init__(self, model: RLFJModel, dt: float, substeps: int, torque_limit,
                 disturbances: Disturbances, x0: np.ndarray):
        self.model = model
        self.n = model.n
        self.dt = dt
        self.substeps = substeps
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.disturbances = disturbances
        self.x = np.array(x0, dtype=float)
        # one plant of one single-link joint: its step runs on Python floats (same arithmetic)
        self._float_model = model.as_floats() if self.x.shape == (6,) else None
        self._float_limits = tuple(float(v) for v in self.torque_limit)
        self.k = 0
        self.failed = np.zeros((2, self.n), dtype=bool)     # failed[i, j]: actuator i+1, joint j
        zero = np.zeros(self.x.shape[:-1] + (self.n,))
        self.applied = (zero, zero)                         # torque held over the last step
        self._pending: list[FaultAction] = []

    @classmethod
    def from_params(cls, p: Mapping, batch_shape: tuple = ()) -> 'Plant':
        """Build from a validated plant parameter set (params.PLANT_PARAMS); the model
        parameters may be arrays (..., n) of a batch of plants, and ``batch_shape`` the shape the
        initial state is broadcast to (every plant starts at ``q0_rad``, ``dq0_rad_s``)."""
        model = model_from_params(p)
        dist = Disturbances(p['T_L_amplitude_Nm'], p['T_L_frequency_rad_s'],
                            p['T_m_amplitude_Nm'], p['T_m_frequency_rad_s'])
        x0 = initial_state(model, p['q0_rad'], p['dq0_rad_s'])
        x0 = np.broadcast_to(x0, tuple(batch_shape) + x0.shape[-1:])
        return cls(model, p['dt_s'], p['substeps'], p['torque_limit_Nm'], dist, x0)

    @property
    def t(self) -> float:
        """Simulated time of the current state [s] (k dt, no accumulated rounding)."""
        return self.k * self.dt

    def blocks(self):
        """(q, dq, q_m1, dq_m1, q_m2, dq_m2), views of the state, each (..., n)."""
        return split_state(self.x, self.n)

    def start_at(self, t: float, x, failed: tuple = ()) -> None:
        """Put the plant in state ``x`` (..., 6 n) at the sample nearest to t [s], with the
        actuators ``failed`` (1, 2) of every joint giving no torque from then on."""
        self.x = np.array(np.broadcast_to(x, self.x.shape), dtype=float)
        self.k = int(round(t / self.dt))
        for a in failed:
            self.failed[a - 1] = True

    def request_fault(self, action: 'FaultAction') -> None:
        """Fail (or restore) an actuator from the first step at or after ``action.at_time``
        [s]; a time already past takes effect at the next step."""
        self._pending.append(action)
        self._pending.sort(key=lambda a: a.at_time)

    def apply_due_faults(self) -> list['FaultAction']:
        """Apply the requested faults due at the current step; return those applied, each
        with ``at_time`` set to the time it took effect (the current t)."""
        due_before = self.t + 1e-6 * self.dt
        applied = []
        while self._pending and self._pending[0].at_time <= due_before:
            a = self._pending.pop(0)
            self.failed[a.actuator - 1, a.joint] = a.failed
            applied.append(replace(a, at_time=self.t))
        return applied

    def step(self, u1: np.ndarray, u2: np.ndarray) -> None:
        """Apply the commands for one sample period and advance the state to t + dt."""
        dist, n = self.disturbances, self.n
        model = self._float_model
        if model is None:
            lim1, lim2 = self.torque_limit
            a1 = np.where(self.failed[0], 0.0, np.clip(u1, -lim1, lim1))
            a2 = np.where(self.failed[1], 0.0, np.clip(u2, -lim2, lim2))
            self.applied = (a1, a2)
            x = split_state(self.x, n)
            model = self.model
        else:                             # the same expressions on floats
            lim1, lim2 = self._float_limits
            a1 = 0.0 if self.failed[0, 0] else min(max(float(u1[0]), -lim1), lim1)
            a2 = 0.0 if self.failed[1, 0] else min(max(float(u2[0]), -lim2), lim2)
            self.applied = (np.array([a1]), np.array([a2]))
            x = tuple(self.x.tolist())
            n = None

        def f(t, x):
            T_L, T_m1, T_m2 = dist(t, n)
            return model.derivative_blocks(x, a1, a2, T_L, T_m1, T_m2)

        h = self.dt / self.substeps
        t0 = self.t
        for s in range(self.substeps):
            x = rk4_step(f, t0 + s * h, x, h)
        self.x = np.array(x, dtype=float) if n is None else np.concatenate(x, axis=-1)
        self.k += 1
