"""Desired link trajectory q_d(t) and its first three derivatives (Section III-A: all bounded)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sinusoid:
    """q_d(t) = a sin(w t) + c per joint; the paper's (5.2) is a = 1, w = 1, c = pi/2."""

    amplitude: np.ndarray
    omega: np.ndarray
    offset: np.ndarray

    def __call__(self, t: float):
        """Return (q_d, dq_d, ddq_d, dddq_d) at time t [s]."""
        a, w = self.amplitude, self.omega
        s, c = np.sin(w * t), np.cos(w * t)
        return a * s + self.offset, a * w * c, -a * w ** 2 * s, -a * w ** 3 * c
