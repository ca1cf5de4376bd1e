"""Desired link trajectory q_d(t) and its first three derivatives (Section III-A: all bounded)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Sinusoid:
    """q_d(t) = a sin(w t) + c per joint; the paper's (5.2) is a = 1, w = 1, c = pi/2.

    Parameters are arrays (n,) (or broadcasting arrays); :meth:`as_floats` gives the one-joint
    trajectory on Python floats, evaluated with :mod:`math` for a float t.
    """

    amplitude: np.ndarray
    omega: np.ndarray
    offset: np.ndarray
    # the factors of the derivatives, a w, -a w^2, -a w^3, evaluated once
    _factors: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        a, w = self.amplitude, self.omega
        object.__setattr__(self, '_factors', (a * w, -a * w ** 2, -a * w ** 3))

    def __call__(self, t):
        """Return (q_d, dq_d, ddq_d, dddq_d) at time t [s] (a float or an array)."""
        wt = self.omega * t
        xp = math if type(wt) is float else np          # the same function, float or array
        s, c = xp.sin(wt), xp.cos(wt)
        aw, aw2, aw3 = self._factors
        return self.amplitude * s + self.offset, aw * c, aw2 * s, aw3 * c

    def as_floats(self) -> 'Sinusoid':
        """The trajectory of one joint with Python floats for its parameters."""
        return Sinusoid(*(float(np.asarray(v).reshape(())) for v in
                          (self.amplitude, self.omega, self.offset)))
