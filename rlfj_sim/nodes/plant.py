"""Plant simulator node: integrates (2.1)-(2.3) and publishes link and motor states.

Publishes, per sample k (t = k dt), one consistent snapshot: /joint_states (links) and
/motor_states (both rotors of every joint) with the same stamp t, and /clock. Holds the
/motor_commands pair answering a sample over the next period (ZOH). Applies actuator faults
requested on /fault_requests and announces each on /fault_events when it takes effect.

Timing (parameter ``mode``):
- lockstep: sample k + 1 is computed only when the command stamped with sample k has arrived,
  so the run is the same whatever the machine load;
- realtime: a wall-clock timer at 1/dt_s steps the plant with the latest command received;
  when none has arrived for ``command_timeout_s`` (wall clock) it applies zero torque until one
  does (a crashed controller must not leave its last torque on), and says so in the log.

Loop figures (logged at the end of the run and on /diagnostics): the latency from publishing a
sample to receiving the command that answers it (p50, p99, max), the wall time of the run and
its real-time factor, and in realtime the periods missed (no answer to a sample before the next
tick) and the periods the wall-clock timer slipped (ticks that came too late to be taken: the
simulated time falls behind the wall clock by that many periods).

/diagnostics (1 Hz): 'plant' (timing, commands, the command timeout) and 'plant: actuators'
(the failed actuators of every joint; ERROR when both actuators of a joint are failed).
"""
from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from diagnostic_msgs.msg import DiagnosticArray

from rlfj_control.core.params import PLANT_PARAMS
from rlfj_control.core.supervision import LatencyHistogram, Watchdog
from rlfj_control.core.timebase import from_ns, set_stamp, stamp_ns, to_ns
from rlfj_control.nodes import wire
from rlfj_control.nodes.common import (CONTROL_QOS, DIAGNOSTICS, DIAGNOSTICS_PERIOD_S,
                                       DIAGNOSTICS_QOS, ERROR, EVENT_QOS, OK, RECENT_S,
                                       STREAM_QOS, WARN, CountedPublisher, declare_parameters,
                                       diagnostic_array, diagnostic_status, spin_node)
from rlfj_msgs.msg import FaultEvent, MotorCommand

from ..plant import FaultAction, Plant

START_GRACE_S = 0.5      # after the subscribers appear, let endpoint matching finish
RESEND_AFTER_S = 2.0     # lockstep: re-publish a sample whose answer has not come
END_LINGER_S = 0.2       # spin after destroying the command subscription (end_command_stream)
SENT_RING = 4096         # publish times kept for the latency of late answers (samples)


class PlantNode(Node):
    """The simulated robot; see the module docstring."""

    def __init__(self):
        super().__init__('plant')
        p = declare_parameters(self, PLANT_PARAMS)
        self.params = p
        self.plant = Plant.from_params(p)
        self.joints = list(p['joints'])
        self.motors = wire.motor_names(self.joints)
        self.lockstep = p['mode'] == 'lockstep'
        self.steps = int(round(p['duration_s'] / p['dt_s'])) if p['duration_s'] > 0 else None
        self.done = False                     # spin_node stops spinning
        self.ended = False                    # the run is over (done follows, END_LINGER_S)
        self.exit_status = 0
        self.rejected = 0
        self.missed = 0                       # realtime: periods without a fresh command
        self._u = (np.zeros(self.plant.n), np.zeros(self.plant.n))
        self._answered = True                 # realtime: command for the last sample arrived
        self._started = False
        self._ready_since = None
        self._published_at = 0.0
        self._started_at = None               # wall clock (monotonic) of sample 0
        self._ended_at = None
        self.latency = LatencyHistogram()     # sample published -> its command received
        self._period_latency = [0.0, 0.0, 0]  # over the diagnostics period: max, sum, n
        self._sent_k = np.full(SENT_RING, -1, dtype=np.int64)
        self._sent_t = np.zeros(SENT_RING)
        timeout = p['command_timeout_s']
        self.command_watchdog = Watchdog(timeout) if timeout > 0 and not self.lockstep else None
        self._rejected_at: float | None = None
        self.pub_diag = CountedPublisher(self, DiagnosticArray, DIAGNOSTICS,
                                         DIAGNOSTICS_QOS)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics)

        self.pub_links = CountedPublisher(self, wire.JointState, wire.JOINT_STATES, STREAM_QOS)
        self.pub_motors = CountedPublisher(self, wire.JointState, wire.MOTOR_STATES, STREAM_QOS)
        self.pub_clock = CountedPublisher(self, Clock, wire.CLOCK, STREAM_QOS)
        self.pub_events = CountedPublisher(self, FaultEvent, wire.FAULT_EVENTS, EVENT_QOS)
        self.sub_commands = self.create_subscription(MotorCommand, wire.MOTOR_COMMANDS,
                                                     self.on_command, CONTROL_QOS)
        self.sub_faults = self.create_subscription(FaultEvent, wire.FAULT_REQUESTS,
                                                   self.on_fault_request, EVENT_QOS)
        self._wait_timer = self.create_timer(0.05, self.wait_to_start)
        self.get_logger().info(
            f"{p['mode']} plant, {len(self.joints)} joint(s) {self.joints}, dt {p['dt_s']} s, "
            f"run {p['duration_s']} s; waiting for {p['start_subscribers']} subscriber(s) "
            f'of {wire.JOINT_STATES}')

    # --- start-up -------------------------------------------------------------------------
    def wait_to_start(self) -> None:
        """Start once the expected subscribers are matched (and a grace period).

        Matched means the DDS endpoints know each other, so the first sample reaches them:
        start_subscribers on /joint_states and /motor_states, all but the controller (which
        does not take /clock) on /clock, a publisher of /motor_commands, and
        start_fault_publishers publishers of /fault_requests (their earlier requests are
        transient local: they arrive on matching, within the grace period).
        """
        need = self.params['start_subscribers']
        ready = (self.pub_links.get_subscription_count() >= need
                 and self.pub_motors.get_subscription_count() >= need
                 and self.pub_clock.get_subscription_count() >= need - 1
                 and (need == 0 or self.sub_commands.get_publisher_count() >= 1)
                 and self.sub_faults.get_publisher_count()
                 >= self.params['start_fault_publishers'])
        if not ready:
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < START_GRACE_S:
            return
        self._wait_timer.cancel()
        self._started = True
        self.get_logger().info('subscribers present: starting at t = 0')
        self._started_at = time.monotonic()
        self.publish_sample()
        if self.lockstep:
            self.create_timer(RESEND_AFTER_S / 4, self.resend_if_stuck)
        else:
            if self.command_watchdog is not None:
                self.command_watchdog.feed(time.monotonic())
            self.create_timer(self.plant.dt, self.realtime_tick)

    # --- one sample ---------------------------------------------------------------------------
    def publish_sample(self) -> None:
        """Apply the faults due now, then publish the state of the current sample."""
        for action in self.plant.apply_due_faults():
            self.publish_fault_event(action)
        self.publish_state()

    def publish_state(self) -> None:
        """Publish /joint_states, /motor_states and /clock of the current sample."""
        plant = self.plant
        ns = to_ns(plant.t)
        q, dq, q_m1, dq_m1, q_m2, dq_m2 = plant.blocks()
        tau1, tau2 = plant.model.spring_torques(q, q_m1, q_m2)
        self.pub_links.publish(wire.joint_state(ns, self.joints, q, dq, tau1 + tau2))
        self.pub_motors.publish(wire.joint_state(
            ns, self.motors, np.concatenate((q_m1, q_m2)), np.concatenate((dq_m1, dq_m2)),
            np.concatenate(plant.applied)))
        clock = Clock()
        set_stamp(clock.clock, ns)
        self.pub_clock.publish(clock)
        self._published_at = time.monotonic()
        slot = plant.k % SENT_RING
        self._sent_k[slot] = plant.k
        self._sent_t[slot] = self._published_at

    def note_answer(self, ns: int, now: float) -> None:
        """Latency of the first command answering the sample stamped ``ns``."""
        k = int(round(from_ns(ns) / self.plant.dt))
        slot = k % SENT_RING
        if k >= 0 and self._sent_k[slot] == k:
            latency = now - self._sent_t[slot]
            self.latency.add(latency)
            period = self._period_latency
            period[0] = max(period[0], latency)
            period[1] += latency
            period[2] += 1
            self._sent_k[slot] = -1

    def slipped(self, now: float) -> int:
        """Realtime: periods the timer skipped so far (the simulated time behind the wall
        clock, in periods); 0 in lockstep or before the start."""
        if self.lockstep or self._started_at is None:
            return 0
        end = self._ended_at if self._ended_at is not None else now
        return max(0, int((end - self._started_at) / self.plant.dt) - self.plant.k)

    def loop_report(self) -> str:
        """The loop figures of the run so far, one line."""
        now = time.monotonic()
        wall = (self._ended_at or now) - (self._started_at or now)
        lat = self.latency.summary_ms()
        text = (f'{wall:.3f} s of wall time for {self.plant.t:g} s (real-time factor '
                f'{self.plant.t / wall if wall > 0 else float("nan"):.3f}); command latency '
                f'p50 {lat["p50_ms"]:.3f} ms, p99 {lat["p99_ms"]:.3f} ms, max '
                f'{lat["max_ms"]:.3f} ms over {lat["n"]} command(s)')
        if not self.lockstep:
            text += f'; timer slipped {self.slipped(now)} period(s)'
        return text

    def finished(self) -> bool:
        return self.steps is not None and self.plant.k >= self.steps

    def advance(self, u1: np.ndarray, u2: np.ndarray) -> None:
        """Hold (u1, u2) over one period, then publish the next sample (or stop at the end)."""
        if self.finished():
            self._ended_at = time.monotonic()
            self.get_logger().info(f'run complete at t = {self.plant.t:g} s '
                                   f'({self.rejected} command(s) rejected, '
                                   f'{self.missed} period(s) missed)')
            self.get_logger().info(f'loop: {self.loop_report()}')
            self.ended = True
            self.end_command_stream()
            return
        self.plant.step(u1, u2)
        self.publish_sample()

    def end_command_stream(self) -> None:
        """At the end of the run: stop taking commands (the subscription goes at once; the
        state publishers stay until every reader has acknowledged the last sample). The
        controller sees that the node which published its states takes no more commands: the
        run ended, and its watchdog has nothing to command.

        The subscription is destroyed from a timer, not inside its own callback, and the node
        spins END_LINGER_S longer: the EventsExecutor lets go of a destroyed entity (and the
        graph loses it) only while it spins, after the callback that destroyed it returned.
        """
        def destroy() -> None:
            once.cancel()
            self.destroy_subscription(self.sub_commands)
            self.create_timer(END_LINGER_S, lambda: setattr(self, 'done', True))
        once = self.create_timer(0.0, destroy)

    def on_command(self, msg: MotorCommand) -> None:
        if not self._started or self.ended:
            return
        now = time.monotonic()
        ns = stamp_ns(msg.header.stamp)
        try:
            order = wire.order_of(msg.joint_names, self.joints, wire.MOTOR_COMMANDS)
            n = len(self.joints)
            u1 = wire.field_array(msg.u_m1, order, n, wire.MOTOR_COMMANDS, 'u_m1')
            u2 = wire.field_array(msg.u_m2, order, n, wire.MOTOR_COMMANDS, 'u_m2')
        except wire.MessageRejected as exc:
            self.rejected += 1
            self._rejected_at = time.monotonic()
            self.get_logger().warn(f'rejected: {exc} ({self.rejected} so far)',
                                   throttle_duration_sec=1.0)
            return
        self.note_answer(ns, now)          # the latency of valid answers only
        answers_current = ns == to_ns(self.plant.t)
        if self.lockstep:
            if answers_current:          # a late answer to an earlier sample is ignored
                self.advance(u1, u2)
        else:
            self._u = (u1, u2)
            self._answered = self._answered or answers_current
            wd = self.command_watchdog
            if wd is not None:
                now = time.monotonic()
                silent = wd.silent_for(now)
                if wd.feed(now):
                    self.get_logger().warn(f'commands again at t = {self.plant.t:.3f} s after '
                                           f'{silent:.3f} s without: torque resumed')

    def check_command_timeout(self) -> None:
        """Realtime: zero torque once no command came for command_timeout_s."""
        wd = self.command_watchdog
        if wd is not None and wd.poll(time.monotonic()):
            self._u = (np.zeros(self.plant.n), np.zeros(self.plant.n))
            self.get_logger().error(
                f'no command for {wd.silent_for(time.monotonic()):.3f} s (command_timeout_s '
                f'{wd.timeout_s:g}) at t = {self.plant.t:.3f} s: applying zero torque')

    def realtime_tick(self) -> None:
        if self.ended:
            return
        self.check_command_timeout()
        if not self._answered:
            self.missed += 1
        self._answered = False
        self.advance(*self._u)

    def resend_if_stuck(self) -> None:
        """Lockstep: a sample unanswered for RESEND_AFTER_S is published again."""
        if not self.ended and time.monotonic() - self._published_at > RESEND_AFTER_S:
            self.get_logger().warn(
                f'no command for t = {self.plant.t:.3f} s in {RESEND_AFTER_S} s: publishing '
                'the sample again', throttle_duration_sec=10.0)
            self.publish_state()

    # --- diagnostics ----------------------------------------------------------------------------
    def actuator_report(self) -> tuple[int, str, dict[str, str]]:
        """Level, message and per-joint text of the failed actuators."""
        failed = self.plant.failed
        per_joint, level, words = {}, OK, []
        for j, joint in enumerate(self.joints):
            down = [i + 1 for i in (0, 1) if failed[i, j]]
            if len(down) == 2:
                per_joint[joint] = 'BOTH actuators failed: no torque on the joint'
                level = ERROR
                words.append(f'{joint}: both actuators failed')
            elif down:
                per_joint[joint] = f'actuator {down[0]} failed'
                level = max(level, WARN)
                words.append(f'{joint}: actuator {down[0]} failed')
            else:
                per_joint[joint] = 'ok'
        return level, '; '.join(words) or 'every actuator ok', per_joint

    def diagnostics(self, now: float) -> list:
        wd = self.command_watchdog
        timed_out = wd is not None and wd.tripped
        recent = self._rejected_at is not None and now - self._rejected_at <= RECENT_S
        if timed_out:
            level, message = WARN, 'no command: zero torque applied'
        elif recent:
            level, message = WARN, f'rejecting commands ({self.rejected} so far)'
        elif self.ended:
            level, message = OK, 'run complete'
        else:
            level, message = OK, 'running' if self._started else 'waiting for subscribers'
        lat = self.latency.summary_ms()
        period_max, period_sum, period_n = self._period_latency
        self._period_latency = [0.0, 0.0, 0]
        timing = diagnostic_status('plant', level, message, {
            'mode': self.params['mode'], 't_s': self.plant.t, 'steps': self.plant.k,
            'missed_periods': self.missed, 'slipped_periods': self.slipped(now),
            'latency_p50_ms': lat['p50_ms'], 'latency_p99_ms': lat['p99_ms'],
            'latency_max_ms': lat['max_ms'],
            'period_latency_max_ms': period_max * 1e3,
            'period_latency_mean_ms': period_sum / period_n * 1e3 if period_n else 0.0,
            'rejected_commands': self.rejected,
            'command_timeout_s': self.params['command_timeout_s'],
            'command_timed_out': timed_out, 'command_timeouts': 0 if wd is None else wd.trips})
        level, message, per_joint = self.actuator_report()
        return [timing, diagnostic_status('plant: actuators', level, message, per_joint)]

    def publish_diagnostics(self) -> None:
        self.pub_diag.publish(diagnostic_array(self, self.diagnostics(time.monotonic())))

    # --- faults -------------------------------------------------------------------------------
    def on_fault_request(self, msg: FaultEvent) -> None:
        if msg.joint not in self.joints or msg.actuator not in (1, 2) \
                or msg.kind not in (FaultEvent.FAILED, FaultEvent.RESTORED):
            self.get_logger().error(
                f'fault request ignored: joint {msg.joint!r} actuator {msg.actuator} '
                f'kind {msg.kind} (joints: {self.joints}, actuators 1 and 2)')
            return
        at = from_ns(stamp_ns(msg.header.stamp))
        if 0 < at < self.plant.t:
            self.get_logger().warn(f'fault request for t = {at:.3f} s arrived at '
                                   f't = {self.plant.t:.3f} s: applied at the next step')
        self.plant.request_fault(FaultAction(at, self.joints.index(msg.joint), msg.actuator,
                                             msg.kind == FaultEvent.FAILED, msg.source))

    def publish_fault_event(self, action: FaultAction) -> None:
        ev = FaultEvent()
        set_stamp(ev.header.stamp, to_ns(action.at_time))
        ev.joint = self.joints[action.joint]
        ev.actuator = action.actuator
        ev.kind = FaultEvent.FAILED if action.failed else FaultEvent.RESTORED
        ev.source = action.source
        self.pub_events.publish(ev)
        word = 'FAILED' if action.failed else 'restored'
        both = self.plant.failed[:, action.joint].all()
        self.get_logger().warn(f'{ev.joint} actuator {ev.actuator} {word} at '
                               f't = {action.at_time:.3f} s ({action.source})'
                               + ('; BOTH actuators of this joint are failed' if both else ''))


def main(args=None) -> int:
    return spin_node(PlantNode, args, in_loop=True)


if __name__ == '__main__':
    sys.exit(main())
