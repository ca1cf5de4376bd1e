"""The RLFJ model with two actuators per joint, (2.1)-(2.4). ROS-free.

State layout used everywhere (plant, offline simulator, tests): a flat vector of 6 n values,
``x = [q, dq, q_m1, dq_m1, q_m2, dq_m2]``, each block one entry per joint.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np


@dataclass(frozen=True)
class SingleLink:
    """A revolute link with a point mass at its tip, the paper's Section V arm.

    M(q) = m L^2, V_m = 0, G(q) = m g L sin q ('sin') or m g L cos q ('cos'); one entry per
    joint (the joints of a 'single_link' model are uncoupled). Friction F is neglected, as in
    Section V.
    """

    mass: np.ndarray
    length: np.ndarray
    gravity: float
    convention: str = 'sin'

    @property
    def n(self) -> int:
        return int(np.size(self.mass))

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """M(q) (2.1), an n x n matrix."""
        return np.diag(self.mass * self.length ** 2)

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """V_m(q, dq) (2.1), an n x n matrix (zero for uncoupled single links)."""
        return np.zeros((self.n, self.n))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """G(q) (2.1)."""
        trig = np.sin(q) if self.convention == 'sin' else np.cos(q)
        return self.mass * self.gravity * self.length * trig

    def forward(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Link acceleration solving M(q) ddq = tau - V_m dq - G (2.1)."""
        return (tau - self.gravity_torque(q)) / (self.mass * self.length ** 2)


@dataclass(frozen=True)
class Actuator:
    """One actuator per joint (index i of the paper): diagonal J_i, B_i, K_i, Gamma_i."""

    J: np.ndarray
    B: np.ndarray
    K: np.ndarray
    gamma: np.ndarray

    @property
    def K_bar(self) -> np.ndarray:
        """Modified stiffness K_bar_i = K_i Gamma_i (2.4)."""
        return self.K * self.gamma


@dataclass(frozen=True)
class RLFJModel:
    """Links plus two actuators per joint: the dynamics (2.1)-(2.3)."""

    links: SingleLink
    act1: Actuator
    act2: Actuator

    @property
    def n(self) -> int:
        return self.links.n

    def windup(self, q: np.ndarray, q_m1: np.ndarray, q_m2: np.ndarray):
        """z_i = q_mi - Gamma_i^-1 q (3.5)."""
        return q_m1 - q / self.act1.gamma, q_m2 - q / self.act2.gamma

    def spring_torques(self, q, q_m1, q_m2):
        """tau_i = K_bar_i z_i (4.2): the torque each actuator supplies to the link."""
        z1, z2 = self.windup(q, q_m1, q_m2)
        return self.act1.K_bar * z1, self.act2.K_bar * z2

    def derivative(self, x: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                   T_L: np.ndarray, T_m1: np.ndarray, T_m2: np.ndarray) -> np.ndarray:
        """dx/dt of (2.1)-(2.3) for applied actuator torques u1, u2 and disturbances."""
        n = self.n
        q, dq, q_m1, dq_m1, q_m2, dq_m2 = x.reshape(6, n)
        tau1, tau2 = self.spring_torques(q, q_m1, q_m2)
        ddq = self.links.forward(q, dq, tau1 + tau2 - T_L)                       # (2.1)
        a1, a2 = self.act1, self.act2
        ddq_m1 = (u1 - a1.B * dq_m1 - a1.gamma * tau1 - T_m1) / a1.J             # (2.2)
        ddq_m2 = (u2 - a2.B * dq_m2 - a2.gamma * tau2 - T_m2) / a2.J             # (2.3)
        return np.concatenate((dq, ddq, dq_m1, ddq_m1, dq_m2, ddq_m2))


def model_from_params(p: Mapping) -> RLFJModel:
    """Build the model from a validated parameter set (see params.MODEL_PARAMS)."""
    arr = lambda name: np.asarray(p[name], dtype=float)  # noqa: E731
    links = SingleLink(arr('link_mass_kg'), arr('link_length_m'), float(p['gravity_mps2']),
                       p['gravity_convention'])
    acts = [Actuator(arr(f'J{i}_kgm2'), arr(f'B{i}_Nms_per_rad'), arr(f'K{i}_Nm_per_rad'),
                     arr(f'gear_ratio_{i}')) for i in (1, 2)]
    return RLFJModel(links, *acts)


def initial_state(model: RLFJModel, q0, dq0) -> np.ndarray:
    """State with the rotors at zero windup: q_mi = q / Gamma_i, dq_mi = dq / Gamma_i."""
    q0 = np.asarray(q0, dtype=float)
    dq0 = np.asarray(dq0, dtype=float)
    g1, g2 = model.act1.gamma, model.act2.gamma
    return np.concatenate((q0, dq0, q0 / g1, dq0 / g1, q0 / g2, dq0 / g2))
