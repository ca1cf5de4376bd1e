"""The floor of Python over DDS here: a bare rclpy ping-pong between two processes.

``python -m benchmarks.pingpong echo`` answers every sensor_msgs/JointState on /bench_ping
with an rlfj_msgs/MotorCommand on /bench_pong carrying the same stamp (what the controller
does, without the law). ``python -m benchmarks.pingpong ping --mode rate|lockstep`` is the
plant's side: 'rate' publishes at a fixed rate from a timer and measures each round trip
(publish to the answer's arrival) and the time of the publish call itself, to the echo (a
reader that sleeps between messages) and to a topic nobody reads; 'lockstep' publishes the
next sample when the answer to the previous one has arrived and counts round trips per
second. The ping prints one JSON line.
Both use the nodes' stream QoS and the executor named by --executor (see benchmarks.executors).

``--messages system`` sends what the system sends per sample, without its work: the ping
publishes a JointState of the links, one of the 2n motors and a /clock per sample; the echo
waits for both halves of a stamp and answers with a MotorCommand, then a ControllerState (the
controller's order). That is the floor of the system's interface; 'bare' (default) is the
floor of one message each way.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

PING, PONG = '/bench_ping', '/bench_pong'
MOTORS, CLOCK, STATE = '/bench_ping_motors', '/bench_clock', '/bench_pong_state'
UNREAD = '/bench_unread'        # a topic nobody reads: the publish call without a delivery


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='pingpong', description=__doc__.splitlines()[0])
    ap.add_argument('role', choices=('ping', 'echo'))
    ap.add_argument('--mode', choices=('rate', 'lockstep'), default='rate')
    ap.add_argument('--rate-hz', type=float, default=1000.0)
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--joints', type=int, default=1)
    ap.add_argument('--executor', default='single')
    ap.add_argument('--messages', choices=('bare', 'system'), default='bare')
    args = ap.parse_args(argv)

    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from rlfj_control.core.timebase import set_stamp, stamp_ns
    from rlfj_control.nodes.common import STREAM_QOS, make_executor
    from rlfj_msgs.msg import ControllerState, MotorCommand
    from rosgraph_msgs.msg import Clock

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node(f'bench_{args.role}')
    joints = [f'joint{j + 1}' for j in range(args.joints)]
    motors = [f'{j}_motor{i}' for i in (1, 2) for j in joints]
    system = args.messages == 'system'
    done = []

    if args.role == 'echo':
        pub = node.create_publisher(MotorCommand, PONG, STREAM_QOS)
        state_pub = node.create_publisher(ControllerState, STATE, STREAM_QOS) if system else None
        halves: dict = {PING: {}, MOTORS: {}}

        def answer(msg: JointState) -> None:
            cmd = MotorCommand(joint_names=msg.name, u_m1=list(msg.position),
                               u_m2=list(msg.velocity))
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)
            if system:
                s = ControllerState(law='robust', joint_names=msg.name)
                s.header.stamp = msg.header.stamp
                for name in ('q_d', 'dq_d', 'e_l', 'de_l', 'r_l', 'u_l', 'eta_1', 'eta_2',
                             'u_eta_1', 'u_eta_2', 'pi_1', 'pi_2', 'u_m1', 'u_m2'):
                    setattr(s, name, list(msg.position))
                state_pub.publish(s)

        def half(topic: str):
            def on_half(msg: JointState) -> None:
                ns = stamp_ns(msg.header.stamp)
                mine, other = halves[topic], halves[MOTORS if topic == PING else PING]
                if ns in other:
                    links = msg if topic == PING else other.pop(ns)
                    other.clear()
                    answer(links)
                else:
                    mine[ns] = msg
            return on_half
        if system:
            for topic in (PING, MOTORS):
                node.create_subscription(JointState, topic, half(topic), STREAM_QOS)
        else:
            node.create_subscription(JointState, PING, answer, STREAM_QOS)
        node.create_subscription(JointState, PING + '_stop', lambda _m: done.append(1),
                                 STREAM_QOS)
    else:
        pub = node.create_publisher(JointState, PING, STREAM_QOS)
        if system:
            motor_pub = node.create_publisher(JointState, MOTORS, STREAM_QOS)
            clock_pub = node.create_publisher(Clock, CLOCK, STREAM_QOS)
        stop_pub = node.create_publisher(JointState, PING + '_stop', STREAM_QOS)
        unread_pub = node.create_publisher(JointState, UNREAD, STREAM_QOS)
        publish_ns = {'reader': [], 'none': []}     # rate mode: the publish call's own time
        total = int(round(args.seconds * args.rate_hz)) if args.mode == 'rate' else None
        sent_at = {}
        rtt = []
        state = {'k': 0, 't0': None, 'started': False}

        def sample(k: int) -> None:
            msg = JointState(name=joints, position=[0.1 * k] * len(joints),
                             velocity=[0.2] * len(joints), effort=[0.0] * len(joints))
            set_stamp(msg.header.stamp, k * 1_000_000)
            sent_at[k] = time.perf_counter_ns()
            pub.publish(msg)
            if args.mode == 'rate':
                publish_ns['reader'].append(time.perf_counter_ns() - sent_at[k])
                t0 = time.perf_counter_ns()
                unread_pub.publish(msg)
                publish_ns['none'].append(time.perf_counter_ns() - t0)
            if system:
                m = JointState(name=motors, position=[0.1 * k] * len(motors),
                               velocity=[0.2] * len(motors), effort=[0.0] * len(motors))
                m.header.stamp = msg.header.stamp
                motor_pub.publish(m)
                clock = Clock()
                clock.clock = msg.header.stamp
                clock_pub.publish(clock)

        def on_pong(msg: MotorCommand) -> None:
            now = time.perf_counter_ns()
            k = stamp_ns(msg.header.stamp) // 1_000_000
            t = sent_at.pop(k, None)
            if t is not None:
                rtt.append(now - t)
            if args.mode == 'lockstep' and state['started']:
                if time.perf_counter() - state['t0'] < args.seconds:
                    state['k'] += 1
                    sample(state['k'])
                else:
                    done.append(1)
        node.create_subscription(MotorCommand, PONG, on_pong, STREAM_QOS)

        def tick() -> None:
            if state['k'] >= total:
                if not sent_at or time.perf_counter() - state['t_end'] > 1.0:
                    done.append(1)
                return
            sample(state['k'])
            state['k'] += 1
            if state['k'] == total:
                state['t_end'] = time.perf_counter()

        def wait_for_echo() -> None:
            if pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1:
                return
            if state['t0'] is None:           # matched: let endpoint matching settle
                state['t0'] = time.perf_counter() + 0.5
            if time.perf_counter() < state['t0'] or state['started']:
                return
            state['started'] = True
            state['t0'] = time.perf_counter()
            starter.cancel()
            if args.mode == 'rate':
                node.create_timer(1.0 / args.rate_hz, tick)
            else:
                sample(0)
        starter = node.create_timer(0.05, wait_for_echo)

    executor = make_executor(args.executor)
    executor.add_node(node)
    deadline = time.monotonic() + args.seconds + 60.0
    try:
        while not done and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    if args.role == 'ping':
        wall = time.perf_counter() - state['t0'] if state['t0'] else float('nan')
        stop_pub.publish(JointState())
        stop_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=2.0))
        ms = np.array(rtt, dtype=float) * 1e-6
        sent = state['k'] if args.mode == 'rate' else state['k'] + 1
        out = {'mode': args.mode, 'messages': args.messages, 'executor': args.executor,
               'joints': args.joints,
               'sent': sent, 'answered': len(rtt), 'wall_s': wall}
        if args.mode == 'rate':
            # a sample not answered within its period, or not at all: what the plant counts as
            # a missed control period, for a loop that does no work
            late = int(np.count_nonzero(ms > 1e3 / args.rate_hz)) + sent - len(rtt)
            out.update(rate_hz=args.rate_hz, late_percent=100.0 * late / max(sent, 1))
            for key, ns in publish_ns.items():
                us = np.array(ns, dtype=float) * 1e-3
                out[f'publish_{key}_p50_us'] = float(np.median(us)) if len(us) else float('nan')
        else:
            out.update(round_trips_per_s=len(rtt) / wall if wall else float('nan'))
        if len(ms):
            out.update(rtt_p50_ms=float(np.percentile(ms, 50)),
                       rtt_p99_ms=float(np.percentile(ms, 99)), rtt_max_ms=float(ms.max()))
        print(json.dumps(out), flush=True)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
