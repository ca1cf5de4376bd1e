"""Robust controller node: one command pair per state sample, (3.15)-(3.17).

Subscribes /joint_states (links) and /motor_states (both rotors of every joint); when both
samples with the same stamp have arrived, runs one step of the law and publishes
/motor_commands (u_m1, u_m2 per joint, stamped with the sample's stamp) and
/controller_state (e_L, r_L, eta_i, Pi_i, u_L, the rho's, ||x||). Parameters: README,
"Parameters"; a valid run-time change takes effect at the next sample, never inside one.

A run-time change of the parameters continues the law's run (its start-up reference, the
integral of e_L and the measured acceleration carry over, ModelDerivativeLaw.continue_from),
so changing a gain does not start the loop anew; a change of law, derivative mode or joints
starts a new start-up from that sample, as does a new time base. The step that the new
parameters make in the commands at that sample fades out over ``change_fade_s``
(rlfj_control.core.transfer: bumpless transfer). The new law is built between samples, in the
parameter call (and a model ramp's next step after a sample's command is out), so the sample
of the change does not carry the build.

Supervision (logic in rlfj_control.core.supervision): a state message with a non-finite value,
an array of the wrong length, unknown names, or a stamp that is stale (older than the last
answered sample) or goes backwards on its topic is rejected, counted per reason and logged
(throttled). Without a valid sample for ``watchdog_s`` (wall clock) the node publishes one
zero-torque command stamped with the last answered sample (a realtime plant or a driver that
holds the latest command applies it; a lockstep plant has already moved past that stamp), unless
no publisher of /joint_states is left (the plant ended its run: nothing to command); control
resumes with the next valid sample, and after a trip a stamp older than before starts a new
time base (a restarted plant). /diagnostics (1 Hz) carries the counts and the state: ERROR while
the watchdog holds zero torque, WARN while rejections are recent or before the first sample;
and the time one step of the law takes in this process (p50, p99, max, in us), to hold against
the sample period on the machine the controller runs on (the exit line gives the same). When
that p99 exceeds half the period (after LAW_COST_SAMPLES steps) the node says so in its log,
once a minute at most: a realtime loop at that rate cannot keep up on this machine. With
``anti_windup`` or ``failure_share_s``, an actuator that the law's actuator check
(rlfj_control.core.actuator_check) finds not delivering its command is logged once and named
on /diagnostics (WARN), and
logged again when it delivers again (restored); with ``failure_share_s`` the log says that the
other actuator takes its share of u_L (3.7) over that time.
"""
from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from rclpy.node import Node

from rlfj_control.core.law import LawOutput, ModelDerivativeLaw, make_law
from rlfj_control.core.transfer import LawChanges
from rlfj_control.core.params import CONTROLLER_PARAMS
from rlfj_control.core.sampled import sampled_data_warnings
from rlfj_control.core.supervision import (REASONS, LatencyHistogram, Rejections, StampGate,
                                           Watchdog)
from rlfj_control.core.timebase import from_ns, set_stamp, stamp_ns
from rlfj_control.nodes import wire
from rlfj_control.nodes.common import (CONTROL_QOS, DIAGNOSTICS, DIAGNOSTICS_PERIOD_S,
                                       DIAGNOSTICS_QOS, ERROR, OK, RECENT_S, STREAM_QOS, WARN,
                                       CountedPublisher, declare_parameters, diagnostic_array,
                                       diagnostic_status, spin_node)
from diagnostic_msgs.msg import DiagnosticArray
from rlfj_msgs.msg import ControllerState, MotorCommand

MAX_UNPAIRED = 100   # samples kept while waiting for the other half of a snapshot
LOG_THROTTLE_S = 1.0  # rejections of one reason are logged at most this often
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # rmw's name for an endpoint of a node not yet known
LAW_COST_SAMPLES = 500   # law steps timed before their cost is held against the period
LAW_COST_SHARE = 0.5     # a p99 law step above this share of the period is warned about
LAW_NOTES = ('length_note', 'split_note')   # what a law found in its start-up, logged once


class ControllerNode(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__('controller')
        self.watchdog: Watchdog | None = None
        self.configure(declare_parameters(self, CONTROLLER_PARAMS, on_change=self.stage))
        # run-time changes: staged and built between samples, taken at the next, faded, ramped
        self.changes = LawChanges(self.params, self.law)
        self.gate = StampGate()
        self.rejections = Rejections()
        self._logged_at: dict[str, float] = {}     # last log of each rejection reason
        self.zero_commands = 0
        self.new_time_bases = 0
        self.source_gone = False
        self._plant_nodes: set = set()
        self._rebase = False
        self.samples = 0
        self.received = 0
        self.non_finite = 0
        self._notes_logged: dict[str, str] = {}   # the law's notes (NOTES) last logged
        self._links: dict[int, tuple] = {}
        self._motors: dict[int, tuple] = {}
        self._last: tuple[int, MotorCommand, ControllerState] | None = None
        self.pub_cmd = CountedPublisher(self, MotorCommand, wire.MOTOR_COMMANDS, STREAM_QOS)
        self.pub_state = CountedPublisher(self, ControllerState, wire.CONTROLLER_STATE,
                                          STREAM_QOS)
        self.pub_diag = CountedPublisher(self, DiagnosticArray, DIAGNOSTICS,
                                         DIAGNOSTICS_QOS)
        self.create_subscription(wire.JointState, wire.JOINT_STATES, self.on_links, CONTROL_QOS)
        self.create_subscription(wire.JointState, wire.MOTOR_STATES, self.on_motors, CONTROL_QOS)
        self._watchdog_timer = self.create_timer(self.watchdog.poll_period_s, self.check_watchdog)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)
        p = self.params
        for warning in sampled_data_warnings(p):       # gains and epsilons against rate_hz
            self.get_logger().warn(warning)
        self.get_logger().info(
            f"law {p['law']} ({p['derivative_mode']} derivatives), joints {self.joints}, "
            f"k_L {p['k_L']}, k_eta {p['k_eta']}, k_pi {p['k_pi']}, alpha {p['alpha_per_s']} 1/s")

    def configure(self, p: dict[str, Any], law=None) -> None:
        """Take the parameters ``p`` into use, with ``law``, their law (None: made here, a new
        run), which a run-time change has made continue the run of the last (LawChanges)."""
        self.params = p
        self.joints = list(p['joints'])
        self.motors = wire.motor_names(self.joints)
        self.law = make_law(p) if law is None else law
        if not getattr(self.law, 'continues_run', False):
            self._failures_logged = set()   # (actuator, joint) logged as not delivering
        self.law_time = LatencyHistogram(bin_s=1e-6, max_s=0.01)   # one step of this law [s]
        if self.watchdog is None:
            self.watchdog = Watchdog(p['watchdog_s'])
        elif self.watchdog.timeout_s != p['watchdog_s']:
            self.watchdog.timeout_s = p['watchdog_s']
            self.watchdog.poll_period_s = p['watchdog_s'] / 4.0
            self._watchdog_timer.cancel()
            self._watchdog_timer = self.create_timer(self.watchdog.poll_period_s,
                                                     self.check_watchdog)

    def stage(self, p: dict[str, Any]) -> None:
        """A validated run-time change: its law built now, between samples, and taken into
        use before the next sample (LawChanges)."""
        self.changes.stage(p)

    # --- input ---------------------------------------------------------------------------
    @property
    def rejected(self) -> int:
        """State messages rejected so far, every reason."""
        return self.rejections.total

    def _reject(self, exc: wire.MessageRejected) -> None:
        """Count a rejection; log it, at most once a second per reason (whatever order the
        executor hands the topics' messages over in, each reason is seen in the log)."""
        now = time.monotonic()
        total = self.rejections.add(exc.reason, now)
        if now - self._logged_at.get(exc.reason, -math.inf) >= LOG_THROTTLE_S:
            self._logged_at[exc.reason] = now
            self.get_logger().warn(f'rejected ({exc.reason}): {exc} ({total} so far)')

    def _check_stamp(self, topic: str, ns: int) -> None:
        """Raise MessageRejected for a stale or backwards stamp; after a watchdog trip such a
        stamp starts a new time base instead (the source restarted its clock)."""
        reason = self.gate.check(topic, ns)
        if reason is None:
            return
        if self.watchdog.tripped:
            self.gate.reset()
            self._links.clear()
            self._motors.clear()
            self._last = None
            self._rebase = True
            return
        last = self.gate.answered if reason == 'stale' else self.gate.newest[topic]
        what = 'the last answered sample' if reason == 'stale' else f'the newest on {topic}'
        raise wire.MessageRejected(f'{topic}: stamp {wire.seconds_text(ns)} is older than '
                                   f'{what} ({wire.seconds_text(last)})', reason)

    def _read_state(self, msg: wire.JointState, names: list, topic: str):
        """(stamp ns, position, velocity) of a valid state message in configured order, or
        None after rejecting and counting it."""
        ns = stamp_ns(msg.header.stamp)
        try:
            order = wire.order_of(msg.name, names, topic)
            position = wire.field_array(msg.position, order, len(names), topic, 'position')
            velocity = wire.field_array(msg.velocity, order, len(names), topic, 'velocity')
            self._check_stamp(topic, ns)
        except wire.MessageRejected as exc:
            self._reject(exc)
            return None
        self.gate.accept(topic, ns)
        return ns, position, velocity

    def on_links(self, msg: wire.JointState) -> None:
        state = self._read_state(msg, self.joints, wire.JOINT_STATES)
        if state is not None:
            ns, q, dq = state
            self._arrived(self._links, ns, (q, dq))

    def on_motors(self, msg: wire.JointState) -> None:
        state = self._read_state(msg, self.motors, wire.MOTOR_STATES)
        if state is not None:
            ns, qm, dqm = state
            half = len(self.motors) // 2
            self._arrived(self._motors, ns, (qm[:half], dqm[:half], qm[half:], dqm[half:]))

    def drain_counter(self) -> int:
        """State messages received: after Ctrl-C the node answers what is still queued."""
        return self.received

    def drain_budget(self) -> int:
        """At most this many state messages after Ctrl-C: both state queues full, and one sample
        in flight (lockstep)."""
        return 2 * (CONTROL_QOS.depth + 1)

    def _arrived(self, store: dict, ns: int, arrays: tuple) -> None:
        self.received += 1
        store[ns] = arrays
        if ns in self._links and ns in self._motors:
            links, motors = self._links.pop(ns), self._motors.pop(ns)
            for d in (self._links, self._motors):        # older halves will never pair
                for old in [k for k in d if k < ns]:
                    del d[old]
            self.on_sample(ns, links, motors)
        elif len(store) > MAX_UNPAIRED:
            del store[min(store)]

    # --- one sample ------------------------------------------------------------------------
    def on_sample(self, ns: int, links: tuple, motors: tuple) -> None:
        if self._last is not None and self._last[0] == ns:      # the plant re-sent a sample
            self.pub_cmd.publish(self._last[1])
            self.pub_state.publish(self._last[2])
            return
        if self._rebase:                  # a new time base: the law starts afresh
            self.changes.restart()
            self.configure(self.changes.params, self.changes.law)
            self._rebase = False
            self.new_time_bases += 1
            self.get_logger().warn(f'new time base: stamps restarted at {wire.seconds_text(ns)} '
                                   'after the watchdog tripped (a restarted plant?)')
        changed = self.changes.before(from_ns(ns), running=self.samples > 0)
        if changed == 'change':          # the run continues (start-up, integral)
            self.configure(self.changes.params, self.changes.law)
            restart = (isinstance(self.law, ModelDerivativeLaw) and not self.law.continues_run
                       and self.samples > 0)
            ramp = self.changes.ramp
            self.get_logger().info('new parameters in effect' + (
                ': a new start-up from this sample (the law, derivative mode or joints changed)'
                if restart else '') + (
                f'; the model in {len(ramp.sets)} steps over '
                f"{self.params['model_change_ramp_s']:g} s" if ramp is not None else ''))
        elif changed == 'ramp':          # the change's law, its model a step on: timed on
            self.params, self.law = self.changes.params, self.changes.law
            if self.changes.ramp is None:
                self.get_logger().info('the model change is complete: the law has its last step')
        q, dq = links
        started = time.perf_counter()
        out = self.law.step(from_ns(ns), q, dq, *motors)
        out = self.changes.after(from_ns(ns), (q, dq, *motors), out)   # the faded steps
        self.law_time.add(time.perf_counter() - started)
        if not all(np.all(np.isfinite(u)) for u in out.u_m):
            self.non_finite += 1
            self.get_logger().error(f'the law gave a non-finite command at {wire.seconds_text(ns)}:'
                                    ' commanding zero torque', throttle_duration_sec=1.0)
            out.u_m = (np.zeros(len(self.joints)), np.zeros(len(self.joints)))
            self.law.sent(out.u_m)
        self.note_failures()
        self.note_law()
        cmd = MotorCommand()
        set_stamp(cmd.header.stamp, ns)
        cmd.joint_names = self.joints
        cmd.u_m1 = out.u_m[0].tolist()
        cmd.u_m2 = out.u_m[1].tolist()
        self.pub_cmd.publish(cmd)         # first: the plant waits for it, not for the state
        state = self.state_message(cmd.header, out)
        self.pub_state.publish(state)
        self._last = (ns, cmd, state)
        self.samples += 1
        self.gate.answer(ns)
        now = time.monotonic()
        silent = self.watchdog.silent_for(now)
        first = not self.watchdog.armed
        if self.watchdog.feed(now):
            self.get_logger().warn(f'valid states again at {wire.seconds_text(ns)} after '
                                   f'{silent:.3f} s: control resumed')
            first = True
        if first:
            self.note_source()
        self.source_gone = False
        self.changes.prepare()        # the law of a ramp's next step, now the command is out

    # --- watchdog and diagnostics -------------------------------------------------------------
    def check_watchdog(self) -> None:
        """Timer: trip after watchdog_s without a valid sample; command zero torque once."""
        now = time.monotonic()
        if not self.watchdog.poll(now):
            return
        silent = self.watchdog.silent_for(now)
        if self.source_ended():
            self.source_gone = True
            self.get_logger().warn(f'no valid state for {silent:.3f} s: the node that published '
                                   f'them takes no more commands (the run ended): nothing to '
                                   'command')
            return
        cmd = MotorCommand()
        set_stamp(cmd.header.stamp, self._last[0])
        cmd.joint_names = self.joints
        cmd.u_m1 = cmd.u_m2 = [0.0] * len(self.joints)
        self.pub_cmd.publish(cmd)
        self.zero_commands += 1
        self.get_logger().error(
            f'watchdog: no valid state for {silent:.3f} s (watchdog_s '
            f'{self.watchdog.timeout_s:g}): commanding zero torque (stamp '
            f'{wire.seconds_text(self._last[0])})')

    def _graph_nodes(self) -> tuple[set, set]:
        """Nodes publishing /joint_states, nodes subscribing /motor_commands. An endpoint
        whose node is not known yet (DDS discovered it before the node's name arrived: rmw
        reports _NODE_NAME_UNKNOWN_) is left out, or a plant recorded under that placeholder
        would look ended once its real name shows."""
        def nodes(infos):
            return {(i.node_namespace, i.node_name) for i in infos
                    if i.node_name != UNKNOWN_NODE}
        return (nodes(self.get_publishers_info_by_topic(wire.JOINT_STATES)),
                nodes(self.get_subscriptions_info_by_topic(wire.MOTOR_COMMANDS)))

    def note_source(self) -> None:
        """Remember the nodes that publish our states and take our commands (a plant)."""
        sources, sinks = self._graph_nodes()
        if sources & sinks:         # kept when it empties: that is what source_ended looks for
            self._plant_nodes = sources & sinks

    def source_ended(self) -> bool:
        """True when the node(s) that both published our states and took our commands no
        longer take commands: the plant ended its run (a crashed process leaves its endpoints
        in the graph until its DDS lease expires, so a crash is not mistaken for an end)."""
        if not self._plant_nodes:
            return False
        _, sinks = self._graph_nodes()
        return not (self._plant_nodes & sinks)

    def diagnostics(self, now: float):
        """The node's DiagnosticStatus: level, message and the counters."""
        wd = self.watchdog
        failures = self.law.actuator_failures()
        if wd.tripped and self.source_gone:
            level, message = WARN, f'no state source: no publisher of {wire.JOINT_STATES}'
        elif wd.tripped:
            level, message = ERROR, (f'watchdog: no valid state for {wd.silent_for(now):.1f} s, '
                                     'zero torque commanded')
        elif not wd.armed:
            level, message = WARN, 'waiting for the first state sample'
        elif self.rejections.recent(now, RECENT_S):
            level, message = WARN, f'rejecting state messages ({self.rejected} so far)'
        elif failures:
            level, message = WARN, '; '.join(self.failure_text(*f) for f in failures)
        else:
            level, message = OK, 'controlling'
        values = {
            'answered': self.samples, 'received': self.received,
            'last_answered_stamp_s': -1.0 if self.gate.answered is None
            else self.gate.answered * 1e-9,
            'rejected': self.rejected,
            **{f'rejected_{r}': self.rejections.counts.get(r, 0) for r in REASONS},
            'watchdog_s': wd.timeout_s, 'watchdog_tripped': wd.tripped,
            'watchdog_trips': wd.trips, 'zero_commands': self.zero_commands,
            'non_finite_commands': self.non_finite, 'new_time_bases': self.new_time_bases,
            'pending_halves': len(self._links) + len(self._motors),
            'actuators_not_delivering': len(failures),
            'measured_link_length_m': getattr(self.law, 'measured_length_m', None) or -1.0,
            **{f'law_step_{k}_us': v for k, v in self.law_step_us().items()},
        }
        return diagnostic_status('controller', level, message, values)

    def failure_text(self, actuator: int, joint: int, t: float) -> str:
        text = (f'actuator {actuator} of {self.joints[joint]} does not deliver its command '
                f'(since t = {t:.3f} s): its deficits no longer drive the anti-windup')
        if getattr(self.law, 'shares', None) is not None:
            text += (f'; actuator {3 - actuator} takes its share of u_L (3.7) over '
                     f'{self.law.shares.duration:g} s')
        return text

    def note_law(self) -> None:
        """Log what the law found in the start-up, each once: the link length
        (identify_link_length) and the springs' split (load_split 'torque')."""
        for name in LAW_NOTES:
            note = getattr(self.law, name, None)
            if note is not None and note != self._notes_logged.get(name):
                self._notes_logged[name] = note
                self.get_logger().info(note)

    def note_failures(self) -> None:
        """Log each actuator the law's check finds failed, and each that delivers again,
        once per change."""
        found = self.law.actuator_failures()
        now = {f[:2] for f in found}
        for f in found:
            if f[:2] not in self._failures_logged:
                self.get_logger().warn(self.failure_text(*f))
        for actuator, joint in sorted(self._failures_logged - now):
            self.get_logger().info(f'actuator {actuator} of {self.joints[joint]} delivers its '
                                   'command again: its deficits drive the anti-windup again'
                                   + ('' if getattr(self.law, 'shares', None) is None else
                                      ', and it gets its share of u_L back'))
        self._failures_logged = now

    def law_step_us(self) -> dict[str, float]:
        """p50, p99 and max of one law step in this process so far [us] (nan before any)."""
        summary = self.law_time.summary_ms()
        return {k: summary[f'{k}_ms'] * 1e3 for k in ('p50', 'p99', 'max')}

    def law_cost_warning(self) -> str | None:
        """The warning for a law too slow for rate_hz here (see the module docstring), or None."""
        n = self.law_time.count
        if n < LAW_COST_SAMPLES:
            return None
        rate = self.params['rate_hz']
        period_us = 1e6 / rate
        p99_us = self.law_step_us()['p99']
        if p99_us <= LAW_COST_SHARE * period_us:
            return None
        return (f'one law step takes {p99_us:.0f} us (p99 of {n} steps), more than '
                f'{LAW_COST_SHARE:.0%} of the {period_us:.0f} us period of rate_hz {rate:g}: a '
                'realtime loop at this rate misses periods on this machine (a lockstep one '
                'runs slower than real time); give the controller a core of its own, or lower '
                'rate_hz and check the gains at it (python -m rlfj_control.core.sampled '
                'PARAMS_FILE)')

    def publish_diagnostics(self) -> None:
        if (warning := self.law_cost_warning()) is not None:
            self.get_logger().warn(warning, throttle_duration_sec=60.0)
        if self.watchdog.armed and not self.watchdog.tripped:
            self.note_source()
        self.pub_diag.publish(diagnostic_array(self, [self.diagnostics(time.monotonic())]))

    def close(self) -> None:
        """Called by spin_node at exit: the counts a user (and the tests) compare with the bag."""
        reasons = ', '.join(f'{r} {c}' for r, c in self.rejections.counts.items() if c)
        self.get_logger().info(f'answered {self.samples} sample(s); rejected {self.rejected} '
                               f'message(s){f" ({reasons})" if reasons else ""}; '
                               f'{self.non_finite} non-finite command(s) replaced; watchdog '
                               f'tripped {self.watchdog.trips} time(s), {self.zero_commands} '
                               'zero command(s); law step ' + ', '.join(
                                   f'{k} {v:.1f} us' for k, v in self.law_step_us().items()))

    def state_message(self, header, out: LawOutput) -> ControllerState:
        s = ControllerState()
        s.header = header
        s.law = self.params['law']
        s.joint_names = self.joints
        for name in ('q_d', 'dq_d', 'e_L', 'de_L', 'r_L', 'u_L'):
            setattr(s, name.lower(), np.asarray(getattr(out, name)).tolist())
        for i in (0, 1):
            setattr(s, f'eta_{i + 1}', out.eta[i].tolist())
            setattr(s, f'u_eta_{i + 1}', out.u_eta[i].tolist())
            setattr(s, f'pi_{i + 1}', out.Pi[i].tolist())
            setattr(s, f'u_m{i + 1}', out.u_m[i].tolist())
            setattr(s, f'rho_eta_{i + 1}', float(out.rho_eta[i]))
            setattr(s, f'rho_pi_{i + 1}', float(out.rho_pi[i]))
        s.rho_l = float(out.rho_L)
        s.gamma_2 = float(out.gamma_2)
        s.x_norm = float(out.x_norm)
        return s


def main(args=None) -> int:
    return spin_node(ControllerNode, args, in_loop=True)


if __name__ == '__main__':
    sys.exit(main())
