"""bringup: the paper's scenario end to end, every node its own process over DDS.

Starts the recorder, the controller, the fault injector and the plant (lockstep by default) as
separate processes with one params file, requests the actuator failure through the real
/fail_actuator service, waits for the plant to finish its run, stops the other nodes with
SIGINT, and prints where the bag is and a short summary read back from the bag.
Ctrl-C at any moment stops every node the same way; the bag stays readable.
"""
from __future__ import annotations

import argparse
import datetime
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Sequence

import yaml

from rlfj_control.core.config import node_params
from rlfj_control.core.params import ParameterError

PACKAGE = 'rlfj_control'
NODES = ('recorder', 'controller', 'fault_injector', 'plant')   # start order
STOP_ORDER = ('plant', 'controller', 'fault_injector', 'recorder')


def package_file(*parts: str) -> Path:
    """A file of the installed package (share/ or lib/), found as `ros2 run` finds it."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        return Path(get_package_prefix(PACKAGE), *parts)
    except PackageNotFoundError:
        raise SystemExit(f'bringup: package {PACKAGE} is not installed in the ament index '
                         '(build with colcon and source install/setup.bash)') from None


def default_bag_path() -> Path:
    return Path('bags') / ('rlfj_' + datetime.datetime.now(datetime.timezone.utc)
                           .strftime('%Y%m%dT%H%M%SZ'))


class NodeProcess:
    """One node as a child process, its output prefixed with its name like ros2 launch."""

    def __init__(self, name: str, argv: list[str], env: dict):
        self.name = name
        self.proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     start_new_session=True)
        self.lines: list[str] = []
        self._pump = threading.Thread(target=self._forward, daemon=True)
        self._pump.start()

    def _forward(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            sys.stdout.write(f'[{self.name}] {line}')
            sys.stdout.flush()

    def wait_for_line(self, words: Sequence[str], timeout: float) -> None:
        """Wait until one output line holds every one of ``words``."""
        deadline = time.monotonic() + timeout
        while not any(all(w in line for w in words) for line in list(self.lines)):
            if self.proc.poll() is not None:
                raise RuntimeError(f'{self.name} exited with status {self.proc.returncode}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'{self.name}: no line with {list(words)} in {timeout:g} s')
            time.sleep(0.05)

    def interrupt(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def wait(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            print(f'bringup: {self.name} did not stop within {timeout:g} s: killing it')
            self.proc.kill()
            code = self.proc.wait()
        self._pump.join(timeout=2.0)
        return code


def call_fail_service(joint: str, actuator: int, at_time: float, timeout: float) -> str:
    """Call /fail_actuator once (a real service call over DDS); return its message."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rlfj_msgs.srv import ActuatorFault
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # Ctrl-C stays bringup's
    node = rclpy.create_node('bringup')
    try:
        client = node.create_client(ActuatorFault, '/fail_actuator')
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'/fail_actuator not available within {timeout:g} s')
        req = ActuatorFault.Request(joint=joint, actuator=actuator, at_time_s=at_time)
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise RuntimeError('/fail_actuator did not answer')
        res = future.result()
        if not res.success:
            raise RuntimeError(f'/fail_actuator refused: {res.message}')
        return res.message
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def summarize(bag: Path) -> str:
    """The scenario figures, read back from the bag."""
    from rlfj_control.bag.summary import bag_summary
    from rlfj_control.core.metrics import format_summary
    return format_summary(bag_summary(bag))


LOCKSTEP_WATCHDOG_S = 1.0

# Fast DDS transports of the nodes when discovery stays on this machine: shared memory for the
# data (a round trip between two rclpy processes takes about half the time it takes over the
# UDP loopback that rmw_fastrtps uses for ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST:
# benchmarks/run.py measures both), UDP on 127.0.0.1 only for discovery.
FASTDDS_PROFILES_ENV = 'FASTRTPS_DEFAULT_PROFILES_FILE'
FASTDDS_LOCALHOST_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor><transport_id>shm</transport_id><type>SHM</type></transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_localhost</transport_id><type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rlfj_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm</transport_id><transport_id>udp_localhost</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def localhost_transport_env(env: dict, directory: Path) -> dict:
    """``env`` for node processes: discovery on localhost unless set, and there (unless a
    Fast DDS profiles file or static peers on other machines are given) the shared-memory
    profile above, written to ``directory``."""
    env = dict(env)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST' and FASTDDS_PROFILES_ENV not in env \
            and not env.get('ROS_STATIC_PEERS'):
        path = Path(directory, 'fastdds_localhost.xml')
        path.write_text(FASTDDS_LOCALHOST_PROFILE)
        env[FASTDDS_PROFILES_ENV] = str(path)
    return env


def _sets(params_file: Path, name: str) -> bool:
    """True when the params file gives the controller ``name`` (in '/**' or its section)."""
    from rlfj_control.core.config import read_params_file
    data = read_params_file(params_file)
    return any(name in data.get(k, {}).get('ros__parameters', {})
               for k in ('/**', 'controller', '/controller'))


def parse_args(argv: Sequence[str] | None):
    ap = argparse.ArgumentParser(prog='bringup', description=__doc__.splitlines()[0])
    ap.add_argument('--params-file', type=Path, default=None,
                    help='ROS 2 params file for every node (default: the installed '
                         'config/tuned.yaml, the best configuration; the paper\'s own numbers '
                         'are in config/paper.yaml)')
    ap.add_argument('--bag', type=Path, default=None,
                    help='bag folder to create (default: bags/rlfj_<UTC time>)')
    ap.add_argument('--fail', action='append', default=None, metavar='JOINT:ACTUATOR@TIME',
                    help="actuator to fail through /fail_actuator and when; the joint '*' is "
                         "every joint; repeat for more (default *:2@3.0: actuator 2 of every "
                         "joint at 3 s, the paper's Fig. 3); 'none' for no failure")
    ap.add_argument('--mode', choices=('lockstep', 'realtime'), default=None,
                    help='override the plant mode of the params file')
    ap.add_argument('--timeout', type=float, default=None,
                    help='wall-clock limit of the run [s] (default: 30 x duration + 60)')
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    params_file = args.params_file or package_file('share', PACKAGE, 'config', 'tuned.yaml')
    try:
        plant = node_params(params_file, 'plant')
        node_params(params_file, 'controller')
        from rlfj_sim.offline import PAPER_FAILURE, parse_faults
        faults = [a for text in (args.fail or [PAPER_FAILURE]) if text != 'none'
                  for a in parse_faults(text, plant['joints'])]
    except (ParameterError, ValueError) as exc:
        print(f'bringup: {exc}', file=sys.stderr)
        return 2
    bag = args.bag or default_bag_path()
    if bag.exists():
        print(f'bringup: bag folder {bag} exists already; name a new one with --bag',
              file=sys.stderr)
        return 2
    bag.parent.mkdir(parents=True, exist_ok=True)
    timeout = args.timeout or 30.0 * plant['duration_s'] + 60.0

    # Node-specific values of a params file win over -p (rcl applies '/**' first), so the
    # overrides go in a second params file, which wins over the first.
    overrides = {'recorder': {'bag_path': str(bag)},
                 'plant': {'start_subscribers': 2, 'start_fault_publishers': 1}}
    if args.mode:
        overrides['plant']['mode'] = args.mode
    # Lockstep: the plant waits for every command, so a short wall-clock stall of a loaded
    # machine must not trip the controller's watchdog (its zero command would be ignored by the
    # plant but land in the bag); unless the params file sets watchdog_s, allow a second.
    if (args.mode or plant['mode']) == 'lockstep' and not _sets(params_file, 'watchdog_s'):
        overrides['controller'] = {'watchdog_s': LOCKSTEP_WATCHDOG_S}
    override_dir = tempfile.TemporaryDirectory(prefix='rlfj_bringup_')
    env = localhost_transport_env(os.environ, Path(override_dir.name))
    os.environ.update(env)        # the service call below too
    override_file = Path(override_dir.name, 'overrides.yaml')
    override_file.write_text(yaml.safe_dump(
        {node: {'ros__parameters': values} for node, values in overrides.items()}))
    lib = package_file('lib', PACKAGE)
    procs: dict[str, NodeProcess] = {}
    status = 0
    t0 = time.monotonic()
    try:
        for name in NODES:
            argv = [str(lib / name), '--ros-args', '--params-file', str(params_file),
                    '--params-file', str(override_file)]
            procs[name] = NodeProcess(name, argv, env)
            if name == 'fault_injector':
                # What the controller publishes reaches the bag only once the recorder's
                # subscriptions are matched with it: the plant starts the run after that.
                procs['recorder'].wait_for_line(
                    ('matched publishers of', '/motor_commands', '/controller_state'), 60.0)
            for fault in (faults if name == 'fault_injector' else []):
                msg = call_fail_service(plant['joints'][fault.joint], fault.actuator,
                                        fault.at_time, timeout=30.0)
                print(f'bringup: /fail_actuator answered: {msg}')
        code = procs['plant'].wait(timeout)
        if code != 0:
            print(f'bringup: the plant exited with status {code}', file=sys.stderr)
            status = 1
        time.sleep(1.0)    # the last samples reach the recorder
    except KeyboardInterrupt:
        print('\nbringup: Ctrl-C: stopping every node')
        status = 130
    except RuntimeError as exc:
        print(f'bringup: {exc}', file=sys.stderr)
        status = 1
    finally:
        for name in STOP_ORDER:
            if name in procs:
                procs[name].interrupt()
                if procs[name].wait(15.0) not in (0, -signal.SIGINT, 130) and status == 0:
                    print(f'bringup: {name} did not exit cleanly', file=sys.stderr)
                    status = 1
    override_dir.cleanup()
    wall = time.monotonic() - t0
    print(f'\nbringup: run took {wall:.1f} s of wall time')
    print(f'bag: {bag}')
    try:
        print(summarize(bag))
    except Exception as exc:  # a summary problem must not hide where the bag is
        print(f'bringup: cannot summarize the bag: {exc}', file=sys.stderr)
        status = status or 1
    return status


if __name__ == '__main__':
    sys.exit(main())
