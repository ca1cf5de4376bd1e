"""The actuator check (rlfj_control/core/actuator_check.py): no working actuator of a plant in
the box is taken for failed, even one held at the limit for seconds; actuator 2 failing
unnoticed at 3 s is found within 0.1 s, and is suspect from the first period that breaks the
rule; and the anti-windup, told so, keeps the failure run that it would spoil with the failed
actuator's commands taken for deficits, also in the samples before it counts as failed."""
import numpy as np
import pytest

from rlfj_control.core.actuator_check import ActuatorCheck
from rlfj_control.core.bounds import Box
from rlfj_control.core.config import node_params
from rlfj_control.core.model import model_from_params
from rlfj_sim.check_issue3 import corner_plants
from rlfj_sim.offline import lockstep, paper_failure, setup

from conftest import CONFIG

PP = node_params(CONFIG / 'robust.yaml', 'plant')
CP = node_params(CONFIG / 'robust.yaml', 'controller')
#: robust.yaml without its link-length measurement: the heavy corners then stay at the limit for
#: over a second (with it, corner++++---- 0.755 s of the first 3 s)
UNMEASURED = dict(CP, identify_link_length=False)


def corner(tag):
    return {name: p for name, p, _ in corner_plants(PP, Box.from_params(CP))}[f'corner{tag}']


def run(pp, fail: bool, seconds: float, check: bool = True, cp=CP):
    """(law, max |e_L| over [4, seconds] s, seconds of commands at the limit) of robust.yaml
    (or ``cp``) on ``pp``."""
    plant, law, steps = setup(dict(pp, duration_s=seconds), cp,
                              paper_failure(PP['joints']) if fail else [])
    if not check:
        law.actuator_check = law.anti_windup.check = None
    late, at_limit = [0.0], [0]

    def observe(k, p, out):
        at_limit[0] += max(abs(float(u[0])) for u in out.u_m) >= 50.0
        if p.t >= 4.0:
            late.append(abs(float(out.e_L[0])))
    lockstep(plant, law, steps, observe)
    return law, max(late), at_limit[0] * plant.dt


@pytest.mark.parametrize('tag, seconds_at_limit', [('++++----', 1.0), ('--------', 0.0)])
def test_working_actuators_are_never_taken_for_failed(tag, seconds_at_limit):
    """corner++++---- (m, L, J x1.5, B, K x0.5) spends over a second at the +/-50 N m limit
    (without the length measurement), corner-------- none: on neither does an actuator break the
    rule of the box."""
    law, _, at_limit = run(corner(tag), False, 3.0, cp=UNMEASURED)
    check = law.actuator_check
    assert not np.any(check.failed), check.failed_at
    assert at_limit > seconds_at_limit or at_limit == seconds_at_limit == 0.0, at_limit


def test_actuator_2_failing_unnoticed_is_found_within_a_tenth_of_a_second():
    law, _, _ = run(PP, True, 3.5)
    check = law.actuator_check
    assert not check.failed[0].any() and check.failed[1].all()
    assert 3.0 < float(check.failed_at[1, 0]) <= 3.1


def test_a_rotor_that_gets_its_command_keeps_the_rule_and_one_that_gets_none_breaks_it():
    """The rule on hand-made samples: a nominal rotor accelerated by exactly u passes; the same
    motion with u = 40 N m sent does not (no J, B, K within +/-50 % explains it), for hold_s."""
    model = model_from_params(CP)
    check = ActuatorCheck(model, Box.from_params(CP), 0.1, hold_s=0.002)
    dt, u = 1e-3, 10.0
    X = np.zeros((6, 1))
    X[0] = X[2] = X[4] = np.pi / 2
    for k in range(4):                      # u_1 = 10 N m accelerates rotor 1: J a = u
        check.update(k * dt, X.copy(), np.array([[u], [40.0]]))
        X[3] += u / model.act1.J[0] * dt
    assert not check.failed[0, 0] and check.failed[1, 0]
    assert check.failed_at[1, 0] == pytest.approx(2 * dt)     # broken over [0, 2 ms]


def test_a_rotor_that_breaks_the_rule_is_suspect_before_it_counts_as_failed():
    model = model_from_params(CP)
    check = ActuatorCheck(model, Box.from_params(CP), 0.1, hold_s=0.002)
    X = np.zeros((6, 1))
    X[0] = X[2] = X[4] = np.pi / 2
    assert check.suspect is None                # nothing tested yet
    for k in range(2):                          # rotor 2 gets none of its 40 N m
        check.update(k * 1e-3, X.copy(), np.array([[0.0], [40.0]]))
    assert check.suspect[:, 0].tolist() == [False, True]
    assert check.failed[:, 0].tolist() == [False, False]


def test_the_deficit_of_a_suspect_actuator_is_not_counted():
    """corner+++--+-+, actuator 2 failing at 3 s: its loop reaches the limit before the check
    counts it as failed. Over those samples xi only decays, xi_k+1 = Ad xi_k: the deficit of
    an actuator whose rotor does not answer its command is not taken for torque the link got
    (with it counted, v = K xi drove actuator 1 too)."""
    plant, law, _ = setup(dict(corner('+++--+-+'), duration_s=3.05), CP,
                          paper_failure(PP['joints']))
    rows = []                     # the law's anti-windup is rebuilt with the measured length

    def observe(k, p, out):
        xi = law.anti_windup.xi
        rows.append((p.t, None if xi is None else xi.copy(), abs(float(out.u_m[1][0]))))
    lockstep(plant, law, 3050, observe)
    t_failed = float(law.actuator_check.failed_at[1, 0])
    assert 3.0 < t_failed < 3.05
    window = [k for k, r in enumerate(rows) if 3.0 < r[0] < t_failed - 1e-9]
    assert max(rows[k][2] for k in window) == 50.0           # at the limit, not yet failed
    assert rows[window[0] - 1][1] is not None                # xi left from the start-up
    Ad = law.anti_windup.gains(3)[1]                         # both channels: not yet failed
    for k in window:
        before, after = rows[k - 1][1], rows[k][1]
        assert (after is None) if before is None else np.allclose(after, before @ Ad.T,
                                                                  rtol=1e-12, atol=1e-15)


def test_the_anti_windup_told_of_the_failure_keeps_the_failure_run():
    """Nominal plant, actuator 2 failing at 3 s: its command runs to the limit. Taken for a
    deficit (no check) it costs the run its 5e-2 rad figure; with the check it does not."""
    _, with_check, _ = run(PP, True, 6.0)
    _, without, _ = run(PP, True, 6.0, check=False)
    assert with_check <= 5e-2 < without, (with_check, without)


def test_a_pause_in_the_samples_is_not_tested_and_a_resent_command_is():
    """Over a gap longer than MAX_PERIOD_S (a watchdog's zero torque in between) nothing is
    known of what was applied: no verdict. A command the caller changed after the law (a fade)
    is the one the next period is tested against."""
    from rlfj_control.core.actuator_check import MAX_PERIOD_S
    model = model_from_params(CP)
    check = ActuatorCheck(model, Box.from_params(CP), 0.1, hold_s=0.0)
    X = np.zeros((6, 1))
    check.update(0.0, X.copy(), np.array([[40.0], [40.0]]))
    check.update(2 * MAX_PERIOD_S, X.copy(), np.array([[40.0], [40.0]]))
    assert check.failed is None                       # the rotors did not move: not tested
    check.resend(np.zeros((2, 1)))                    # what was actually sent: 0 N m
    check.update(2 * MAX_PERIOD_S + 1e-3, X.copy(), np.zeros((2, 1)))
    assert check.failed is not None and not check.failed.any()


def test_a_restored_actuator_counts_as_delivering_again():
    """Nominal plant, actuator 2 failing at 3 s and restored at 3.5 s (the plant's
    /restore_actuator): found failed after 3 s, delivering again within 0.1 s of 3.5 s, and
    actuator 1 never taken for failed."""
    from rlfj_sim.plant import FaultAction
    plant, law, steps = setup(dict(PP, duration_s=4.0), CP)
    plant.request_fault(FaultAction(3.0, 0, 2, True))
    plant.request_fault(FaultAction(3.5, 0, 2, False))
    seen = []
    lockstep(plant, law, steps, lambda k, p, out: seen.append(
        (p.t, bool(law.actuator_check.failed is not None
                   and law.actuator_check.failed[1, 0]))))
    failed_times = [t for t, f in seen if f]
    assert failed_times and 3.0 < failed_times[0] <= 3.1
    assert 3.5 < failed_times[-1] <= 3.6
    assert not law.actuator_check.failed.any()
