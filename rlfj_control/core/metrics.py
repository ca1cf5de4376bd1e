"""Run metrics over time windows: max |e_L|, RMS torque. ROS-free (numpy arrays in)."""
from __future__ import annotations

import math

import numpy as np


def window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """Boolean mask of the samples with start <= t < end (end = inf for the rest of the run)."""
    return (t >= start) & (t < end)


def max_abs(values: np.ndarray, mask: np.ndarray) -> float:
    """max |v| over the masked samples (all joints); nan when the window is empty."""
    sel = np.abs(values[mask])
    return float(np.max(sel)) if sel.size else math.nan


def rms(values: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Root mean square over the masked (default: all) samples, all joints; nan when empty."""
    sel = values if mask is None else values[mask]
    return float(np.sqrt(np.mean(sel ** 2))) if sel.size else math.nan


def scenario_summary(t: np.ndarray, e_L: np.ndarray, tau1: np.ndarray, tau2: np.ndarray,
                     fault_time: float | None) -> dict[str, float]:
    """The figures bringup and the offline simulator print after the paper's scenario.

    ``t`` are the times of the ``e_L`` samples; ``tau1``, ``tau2`` the applied actuator torques
    of every sample (they may come from another topic, sampled at other times); with no fault,
    the 'after' figure is nan.
    """
    tf = math.inf if fault_time is None else fault_time
    return {
        'max_abs_e_L_before_fault_rad': max_abs(e_L, window(t, 0.0, tf)),
        'max_abs_e_L_after_fault_rad': max_abs(e_L, window(t, tf, math.inf)),
        # The same without the first second of the run (start-up) and of the failure:
        'max_abs_e_L_1s_to_fault_rad': max_abs(e_L, window(t, 1.0, tf)),
        'max_abs_e_L_fault+1s_to_end_rad': max_abs(e_L, window(t, tf + 1.0, math.inf)),
        'rms_u_m1_Nm': rms(tau1),
        'rms_u_m2_Nm': rms(tau2),
        'fault_time_s': math.nan if fault_time is None else fault_time,
    }


def format_summary(summary: dict[str, float]) -> str:
    """One figure a line, for a terminal."""
    return '\n'.join(f'  {k:32s} {v:.6g}' for k, v in summary.items())
