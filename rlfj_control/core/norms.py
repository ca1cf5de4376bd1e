"""Norms used by the robust terms: Euclidean, and the smooth norms (3.45) of Remark 3.5."""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

Norm = Callable[[np.ndarray], float]


def euclid(y: np.ndarray) -> float:
    """||y||, the Euclidean norm."""
    return math.sqrt(float(np.dot(y, y)))


def smooth_s(sigma: float) -> Norm:
    """||y||_s = sqrt(y^T y + sigma) (3.45); ||y||_s >= ||y|| (3.46)."""
    return lambda y: math.sqrt(float(np.dot(y, y)) + sigma)


def smooth_m(sigma: float) -> Norm:
    """||y||_m = sqrt(y^T y + sigma) - sqrt(sigma) (3.45); ||y||_m <= ||y|| (3.46)."""
    root = math.sqrt(sigma)
    return lambda y: math.sqrt(float(np.dot(y, y)) + sigma) - root
