"""The actuators' shares of u_L in (3.7) (rlfj_control/core/shares.py, parameter
failure_share_s): the shares the actuators left take over, their smooth ramp, and what they do
in the paper's scenario (actuator 2 failing unnoticed at 3 s, nominal plant, robust.yaml)."""
import numpy as np

from rlfj_control.core.config import node_params
from rlfj_control.core.params import CONTROLLER_PARAMS, validate
from rlfj_control.core.shares import ShareSchedule, failover_shares, quintic
from rlfj_sim.offline import lockstep, paper_failure, setup
from rlfj_sim.plant import FaultAction

from conftest import CONFIG

PP = node_params(CONFIG / 'robust.yaml', 'plant')
# robust.yaml with the paper's split before a failure (its load_split 'torque': test_motor_fit.py)
CP = validate(CONTROLLER_PARAMS, dict(node_params(CONFIG / 'robust.yaml', 'controller'),
                                      load_split='windup'))


def test_the_actuators_left_take_the_failed_ones_share_of_the_model_torque():
    """sum of s_i K_bar_hat_i over the delivering actuators stays K_bar_hat_T; a failed one
    keeps 1; a joint with none left, and one with both, keeps the paper's split."""
    equal = np.array([[10.0], [10.0]])
    unequal = np.array([[20.0], [10.0]])             # K_bar_1 = 2 K_bar_2 (Section IV)
    f = np.array
    assert failover_shares(equal, f([[False], [True]])).tolist() == [[2.0], [1.0]]
    assert failover_shares(unequal, f([[False], [True]])).tolist() == [[1.5], [1.0]]
    assert failover_shares(unequal, f([[True], [False]])).tolist() == [[1.0], [3.0]]
    assert failover_shares(equal, f([[True], [True]])).tolist() == [[1.0], [1.0]]
    assert failover_shares(equal, f([[False], [False]])).tolist() == [[1.0], [1.0]]
    # (actuator, run, joint): run 0 without actuator 2, run 1 with both
    batch = failover_shares(unequal, f([[[False], [False]], [[True], [False]]]))
    assert batch[:, 0, 0].tolist() == [1.5, 1.0] and batch[:, 1, 0].tolist() == [1.0, 1.0]


def test_the_ramp_is_a_quintic_with_rate_and_curvature_zero_at_both_ends():
    T = 1.5
    s = np.linspace(0.0, 1.0, 301)
    p, dp, ddp = quintic(s, T)
    assert p[0] == 0.0 and p[-1] == 1.0 and np.all(np.diff(p) >= 0.0)
    assert dp[0] == dp[-1] == ddp[0] == ddp[-1] == 0.0
    h = 1e-6
    mid = np.linspace(0.05, 0.95, 19)
    num_dp = (quintic(mid + h / T, T)[0] - quintic(mid - h / T, T)[0]) / (2 * h)
    num_ddp = (quintic(mid + h / T, T)[1] - quintic(mid - h / T, T)[1]) / (2 * h)
    assert np.allclose(num_dp, quintic(mid, T)[1], rtol=1e-6, atol=1e-8)
    assert np.allclose(num_ddp, quintic(mid, T)[2], rtol=1e-5, atol=1e-6)


def test_a_change_of_target_midway_starts_from_where_the_share_is():
    sched = ShareSchedule(np.array([[10.0], [10.0]]), 1.0)
    sched.retarget(0.0, np.array([[False], [False]]))
    assert sched.ramp is None                        # nothing failed: the paper's split
    sched.retarget(3.0, np.array([[False], [True]]))
    assert sched.at(3.5)[0][:, 0].tolist() == [1.5, 1.0]          # p(1/2) = 1/2
    assert sched.at(4.0)[0][:, 0].tolist() == [2.0, 1.0]
    sched.retarget(3.25, np.array([[False], [False]]))          # restored a quarter way in
    before = ShareSchedule(np.array([[10.0], [10.0]]), 1.0)
    before.retarget(3.0, np.array([[False], [True]]))
    assert sched.at(3.25)[0][0, 0] == before.at(3.25)[0][0, 0]   # continuous
    assert sched.at(4.25)[0][:, 0].tolist() == [1.0, 1.0]


def test_the_shares_do_not_need_the_anti_windup():
    """failure_share_s alone runs the law's actuator check: without anti_windup it still finds
    actuator 2 failed and actuator 1 takes the share (nominal plant, no saturation to recover
    from, so the failure figure is met as with it)."""
    cp = validate(CONTROLLER_PARAMS, dict(CP, anti_windup=False))
    law, t, e, _ = run(cp, 10.0, paper_failure(PP['joints']))
    assert law.anti_windup is None and law.actuator_check.failed[:, 0].tolist() == [False, True]
    assert law.shares.at(10.0)[0][:, 0].tolist() == [2.0, 1.0]
    assert late_error(t, e) <= 5e-3, late_error(t, e)


def run(cp, seconds, faults=(), observe=None):
    plant, law, steps = setup(dict(PP, duration_s=seconds), cp)
    for f in faults:
        plant.request_fault(f)
    e, u = [], []

    def record(k, p, out):
        e.append((p.t, abs(float(out.e_L[0]))))
        u.append([float(x[0]) for x in out.u_m])
        if observe is not None:
            observe(p, law)
    lockstep(plant, law, steps, record)
    t, e = np.array(e).T
    return law, t, e, np.array(u)


def late_error(t, e):
    return float(np.max(e[t >= 4.0]))


def test_actuator_1_takes_the_share_and_the_run_meets_the_nominal_failure_figure():
    """Nominal plant, actuator 2 failing unnoticed at 3 s: with the shares moved (robust.yaml,
    1.5 s) max |e_L| over [4, 10] s meets the acceptance figure 5e-3 rad, which the paper's
    fixed split misses (the observer's leak: only k_I_L carries the lost share)."""
    failure = paper_failure(PP['joints'])
    law, t, e, u = run(CP, 10.0, failure)
    _, t0, e0, _ = run(dict(CP, failure_share_s=0.0), 10.0, failure)
    assert law.shares.at(10.0)[0][:, 0].tolist() == [2.0, 1.0]
    assert late_error(t, e) <= 5e-3 < late_error(t0, e0), (late_error(t, e), late_error(t0, e0))
    k = t >= 3.0        # the ramp asks for no step: actuator 1's command stays smooth
    assert np.max(np.abs(np.diff(u[k, 0]))) < 0.5      # 0.09 N m; 100 with a 0.01 s ramp


def test_without_a_failure_the_run_is_the_papers_split_bit_for_bit():
    _, t, e, u = run(CP, 2.0)
    _, _, e0, u0 = run(dict(CP, failure_share_s=0.0), 2.0)
    assert np.array_equal(e, e0) and np.array_equal(u, u0)


def test_a_restored_actuator_gets_its_share_back():
    """Failed at 3 s, restored at 3.5 s (the plant's /restore_actuator): the shares return
    to 1 over failure_share_s after the check sees actuator 2 deliver again."""
    faults = (FaultAction(3.0, 0, 2, True), FaultAction(3.5, 0, 2, False))
    law, _, _, _ = run(CP, 3.6 + CP['failure_share_s'], faults)
    assert law.shares.ramp is not None
    assert law.shares.at(3.6 + CP['failure_share_s'])[0][:, 0].tolist() == [1.0, 1.0]


def test_a_parameter_change_continues_the_ramp_with_the_duration_it_started_with():
    """law.continue_from hands the schedule over (take_state): a new failure_share_s applies to
    the next change of shares, not to the ramp under way; the same verdict again is no change."""
    failed = np.array([[False], [True]])
    old = ShareSchedule(np.array([[10.0], [10.0]]), 1.0)
    old.retarget(3.0, failed)
    new = ShareSchedule(np.array([[10.0], [10.0]]), 2.0)
    new.take_state(old)
    new.retarget(3.2, failed.copy())                             # the same verdict: no new ramp
    assert new.at(3.5)[0][0, 0] == old.at(3.5)[0][0, 0] == 1.5
    new.retarget(3.5, np.array([[False], [False]]))             # restored: a 2 s ramp back
    assert new.at(4.5)[0][0, 0] == 1.25 and new.at(5.5)[0][0, 0] == 1.0
