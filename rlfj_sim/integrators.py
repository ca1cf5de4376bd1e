"""Fixed-step integrators for the plant."""
from __future__ import annotations

from typing import Callable

Derivative = Callable[[float, tuple], tuple]


def rk4_step(f: Derivative, t: float, x: tuple, h: float) -> tuple:
    """One classical Runge-Kutta step of size h from (t, x) for dx/dt = f(t, x).

    The state x is a tuple of blocks (arrays of any shape, or floats) that f takes and returns;
    each block is advanced with the same arithmetic (so one plant's Python floats and a batch's
    arrays give the same numbers, and floats need no numpy call per operation).
    """
    def ax(a, c, b):                            # a + c b, block by block
        return tuple([ai + c * bi for ai, bi in zip(a, b)])

    k1 = f(t, x)
    k2 = f(t + 0.5 * h, ax(x, 0.5 * h, k1))
    k3 = f(t + 0.5 * h, ax(x, 0.5 * h, k2))
    k4 = f(t + h, ax(x, h, k3))
    return tuple([xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
                  for xi, a, b, c, d in zip(x, k1, k2, k3, k4)])
