"""Nodes on two hosts: the plant and the controller in two network namespaces (issue 6).

The test builds two network namespaces joined by a veth pair (10.77.<domain>.1 and .2), runs
the plant, the recorder and the fault injector in the first ("the robot") and the controller in
the second ("the control PC"), with Fast DDS on UDPv4 only (no shared-memory transport, which
would bypass the network between processes of one machine) and multicast discovery on the
subnet (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET), as README's "Nodes on separate machines" tells
users. The paper's scenario (config/tuned.yaml, lockstep, actuator 2 failed at t = 3 s
through /fail_actuator) must pass as on one host: every sample answered, the same trace as the
offline run, the same tracking, and the traffic on the veth pair. Skips, saying why, where it
may not create network namespaces.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from rlfj_control.bag.reader import FAILED, read_bag
from rlfj_control.core.config import node_params
from rlfj_sim.offline import parse_fault, simulate

from conftest import CONFIG, DOMAIN_ID
from helpers import NodeProcess

STEPS = 10_000
PARAMS = CONFIG / 'tuned.yaml'
TOPICS = ('/joint_states', '/motor_states', '/motor_commands', '/controller_state',
          '/fault_requests', '/fault_events', '/clock')


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=20)


class Hosts:
    """Two network namespaces ``robot`` and ``pc`` joined by a veth pair."""

    def __init__(self) -> None:
        tag = f'rlfj{os.getpid()}'
        self.ns = {'robot': tag + 'r', 'pc': tag + 'p'}
        self.dev = {'robot': tag[:12] + 'r', 'pc': tag[:12] + 'p'}     # <= 15 characters
        self.addr = {'robot': f'10.77.{DOMAIN_ID}.1', 'pc': f'10.77.{DOMAIN_ID}.2'}
        self.created: list[str] = []

    def up(self) -> None:
        for ns in self.ns.values():
            res = _ip('netns', 'add', ns)
            if res.returncode != 0:
                self.down()
                pytest.skip(f'cannot create a network namespace (needs root or CAP_SYS_ADMIN '
                            f'and CAP_NET_ADMIN): ip netns add: {res.stderr.strip()}')
            self.created.append(ns)
        steps = [('link', 'add', self.dev['robot'], 'netns', self.ns['robot'], 'type', 'veth',
                  'peer', 'name', self.dev['pc'], 'netns', self.ns['pc'])]
        for host in ('robot', 'pc'):
            steps += [('-n', self.ns[host], 'link', 'set', 'lo', 'up'),
                      ('-n', self.ns[host], 'addr', 'add', self.addr[host] + '/24', 'dev',
                       self.dev[host]),
                      ('-n', self.ns[host], 'link', 'set', self.dev[host], 'up'),
                      # DDS discovery multicasts to 239.255.0.1: without a route for it (a
                      # namespace has no default route) the kernel may send it nowhere
                      ('-n', self.ns[host], 'route', 'add', '224.0.0.0/4', 'dev',
                       self.dev[host])]
        for step in steps:
            res = _ip(*step)
            if res.returncode != 0:
                self.down()
                pytest.skip(f'cannot set up the veth pair: ip {" ".join(step)}: '
                            f'{res.stderr.strip()}')

    def down(self) -> None:
        for ns in self.created:
            _ip('netns', 'del', ns)          # deletes its end of the veth pair, and the pair
        self.created.clear()

    @staticmethod
    def env(host: str) -> dict[str, str]:
        """DDS settings of a node on either host: multicast discovery on the subnet (the veth
        link, private to the two namespaces, so no other test run can meet these nodes)."""
        return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}

    def prefix(self, host: str) -> list[str]:
        return ['ip', 'netns', 'exec', self.ns[host]]

    def bytes_received(self, host: str) -> int:
        res = _ip('-n', self.ns[host], '-s', '-j', 'link', 'show', self.dev[host])
        return int(json.loads(res.stdout)[0]['stats64']['rx']['bytes'])


@pytest.fixture(scope='module')
def hosts():
    if shutil.which('ip') is None:
        pytest.skip('needs iproute2 (the ip command) to create network namespaces')
    h = Hosts()
    h.up()
    yield h
    h.down()


@pytest.fixture(scope='module')
def run(hosts, tmp_path_factory):
    """The scenario across the two hosts; returns the bag, the veth byte counts, the logs."""
    folder = tmp_path_factory.mktemp('two_hosts')
    bag_path = folder / 'bag'
    overrides = folder / 'overrides.yaml'      # as bringup writes them for a lockstep run
    overrides.write_text(yaml.safe_dump({
        'recorder': {'ros__parameters': {'bag_path': str(bag_path)}},
        'plant': {'ros__parameters': {'start_subscribers': 2}},
        'controller': {'ros__parameters': {'watchdog_s': 1.0}}}))
    args = ['--ros-args', '--params-file', str(PARAMS), '--params-file', str(overrides)]
    procs: dict[str, NodeProcess] = {}

    def start(host: str, name: str, module: str) -> NodeProcess:
        procs[name] = NodeProcess(module, args, env=hosts.env(host), prefix=hosts.prefix(host))
        return procs[name]

    try:
        recorder = start('robot', 'recorder', 'rlfj_control.nodes.recorder')
        controller = start('pc', 'controller', 'rlfj_control.nodes.controller')
        # The controller's publishers, seen from the other host, matched by the recorder.
        try:
            recorder.wait_for_line(r'matched publishers of:.*/controller_state.*/motor_commands',
                                   timeout=90)
        except AssertionError as exc:
            raise AssertionError(f'{exc}\ncontroller:\n{controller.output()}') from None
        start('robot', 'fault_injector', 'rlfj_control.nodes.fault_injector')
        call = subprocess.run(
            [*hosts.prefix('robot'), sys.executable, '-c',
             'from rlfj_control.bringup import call_fail_service; '
             "print(call_fail_service('joint1', 2, 3.0, timeout=60.0))"],
            env={**os.environ, **hosts.env('robot')}, capture_output=True, text=True,
            timeout=120)
        assert call.returncode == 0, call.stderr
        plant = start('robot', 'plant', 'rlfj_sim.nodes.plant')
        assert plant.wait(timeout=600) == 0, plant.output()
        for name in ('controller', 'fault_injector', 'recorder'):     # bringup's stop order
            procs[name].signal()
            assert procs[name].wait(timeout=30) in (0, -2, 130), procs[name].output()
        received = {h: hosts.bytes_received(h) for h in ('robot', 'pc')}
        return read_bag(bag_path, require=TOPICS), received, call.stdout, controller.output()
    finally:
        for proc in procs.values():
            proc.stop()


def test_every_sample_answered_across_the_hosts(run):
    bag, _, answer, controller_log = run
    expected = np.arange(STEPS + 1) * 1e-3
    for stream in (bag.joint_states, bag.motor_states, bag.motor_commands,
                   bag.controller_state):
        np.testing.assert_allclose(stream.stamp, expected, rtol=0, atol=1e-12)
    assert 'answered 10001 sample(s)' in controller_log
    assert [(f.stamp_s, f.joint, f.actuator, f.kind) for f in bag.fault_events] == \
        [(3.0, 'joint1', 2, FAILED)]
    assert 'joint1' in answer


def test_the_scenario_passes_as_on_one_host(run):
    """The same trace as the offline run (and so as a one-host lockstep run, test_scenario)
    and the tracking of config/tuned.yaml: [1, 3] s <= 1e-3 rad, [4, 10] s <= 5e-3 rad."""
    bag = run[0]
    pp, cp = node_params(PARAMS, 'plant'), node_params(PARAMS, 'controller')
    trace = simulate(pp, cp, [parse_fault('joint1:2@3.0', pp['joints'])])
    assert np.max(np.abs(bag.joint_states.position - trace.q())) <= 1e-9
    assert np.max(np.abs(bag.motor_commands.u_m1[:, 0] - trace.command[:, 0, 0])) <= 1e-9
    t, e = bag.controller_state.stamp, np.abs(bag.controller_state.e_L[:, 0])
    assert np.max(e[(t >= 1) & (t < 3)]) <= 1e-3
    assert np.max(e[(t >= 4) & (t <= 10)]) <= 5e-3


def test_states_and_commands_crossed_the_veth_pair(run):
    """Each side received at least one message per sample over the link: the states on the
    controller's side, the commands on the plant's (a JointState or a command pair on the
    wire is > 60 bytes; discovery alone is a few kB)."""
    received = run[1]
    assert received['pc'] > 60 * STEPS
    assert received['robot'] > 60 * STEPS
