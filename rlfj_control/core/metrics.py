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


# --- The metrics of `analyze` / `compare` (issue 4) -------------------------------------------

SETTLE_S = 1.0   # start-up excluded from the pre-fault window: [SETTLE_S, fault) [s]


def total_variation(u: np.ndarray) -> np.ndarray:
    """sum_k |u[k+1] - u[k]| of every column of u (N, m): how much a command moves."""
    u = np.asarray(u, dtype=float).reshape(len(u), -1)
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0) if len(u) > 1 else np.zeros(u.shape[1])


def samples_at_limit(u: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Number of samples of every column of u (N, m) with |u| >= its limit (m,) [N m]."""
    return np.sum(np.abs(u) >= np.asarray(limit, dtype=float) * (1.0 - 1e-12), axis=0)


def recovery_time(t: np.ndarray, e_abs: np.ndarray, fault_time: float,
                  threshold: float) -> float:
    """Time from ``fault_time`` until ``e_abs`` (N,) is below ``threshold`` and stays so.

    The recovery instant is the first sample after the last sample at or after the fault with
    e_abs >= threshold (the fault time itself if there is none); inf if the last sample of the
    run is still at or above the threshold (not recovered within the run), nan without samples
    after the fault or without a finite threshold.
    """
    after = t >= fault_time
    if not np.any(after) or not math.isfinite(threshold):
        return math.nan
    ta, ea = t[after], e_abs[after]
    above = np.flatnonzero(ea >= threshold)
    if above.size == 0:
        return 0.0
    last = above[-1]
    return math.inf if last == len(ta) - 1 else float(ta[last + 1] - fault_time)


def run_metrics(t: np.ndarray, e_L: np.ndarray, t_tau: np.ndarray, tau: np.ndarray,
                u_cmd: np.ndarray, motors: list[str], fault_time: float | None,
                torque_limit: np.ndarray | None = None,
                settle_s: float = SETTLE_S) -> dict[str, float]:
    """The metrics table of ``analyze``, one name (with its unit) -> value.

    ``e_L`` (N, n) at times ``t``; ``tau`` the applied torques (M, 2n) at times ``t_tau``,
    columns named ``motors`` (every joint's actuator 1, then every joint's actuator 2);
    ``u_cmd`` the commands (K, 2n), same columns; ``torque_limit`` per column [N m] or None.
    |e_L| is max over joints per sample. Windows: start-up [0, settle_s), before the fault
    [settle_s, fault), after it [fault, end] (without a fault, 'before' runs to the end and the
    'after' figures are nan). Recovery: from the fault until |e_L| is back under twice its
    maximum over [settle_s, fault) and stays there (:func:`recovery_time`); the start-up
    transient is excluded from that maximum. Torque ratio: RMS applied torque of actuator 1
    over actuator 2 of each joint before the fault (the load sharing of Section IV).
    """
    tf = math.inf if fault_time is None else float(fault_time)
    e_abs = np.max(np.abs(e_L.reshape(len(e_L), -1)), axis=1)
    start, before = window(t, 0.0, settle_s), window(t, settle_s, tf)
    after = window(t, tf, math.inf)
    pre_max = max_abs(e_abs, before)
    out = {
        'fault_time_s': math.nan if fault_time is None else tf,
        'max_abs_e_L_startup_rad': max_abs(e_abs, start),
        'max_abs_e_L_before_fault_rad': pre_max,
        'rms_e_L_before_fault_rad': rms(e_L, before),
        'max_abs_e_L_after_fault_rad': max_abs(e_abs, after),
        'rms_e_L_after_fault_rad': rms(e_L, after),
        'recovery_threshold_rad': 2.0 * pre_max,
        'recovery_time_s': (math.nan if fault_time is None
                            else recovery_time(t, e_abs, tf, 2.0 * pre_max)),
    }
    tb, ta = window(t_tau, settle_s, tf), window(t_tau, tf, math.inf)
    for j, m in enumerate(motors):
        out[f'rms_tau_{m}_Nm'] = rms(tau[:, j])
        out[f'rms_tau_{m}_before_fault_Nm'] = rms(tau[:, j], tb)
        out[f'rms_tau_{m}_after_fault_Nm'] = rms(tau[:, j], ta)
    n = len(motors) // 2
    for j in range(n):
        r1, r2 = rms(tau[:, j], tb), rms(tau[:, n + j], tb)
        out[f'torque_ratio_{motors[j]}_to_{motors[n + j]}_before_fault'] = (
            r1 / r2 if r2 > 0 else math.nan)
    for m, tv in zip(motors, total_variation(u_cmd)):
        out[f'total_variation_u_{m}_Nm'] = float(tv)
    counts = (samples_at_limit(u_cmd, torque_limit) if torque_limit is not None
              else np.full(len(motors), math.nan))
    for m, c in zip(motors, counts):
        out[f'samples_at_limit_u_{m}'] = float(c)
    return out
