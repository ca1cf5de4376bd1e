"""bringup beyond the default run: Ctrl-C in the middle, and the realtime mode."""
from __future__ import annotations

import re
import signal
import subprocess
import time

import numpy as np
import yaml

from rlfj_control.bag.reader import FAILED, RESTORED, read_bag, read_mcap_independent
from rlfj_control.core.config import node_params
from rlfj_sim.offline import simulate

from conftest import CONFIG, executable, run_command


def short_config(tmp_path, **plant):
    data = yaml.safe_load((CONFIG / 'paper.yaml').read_text())
    data['plant']['ros__parameters'].update(plant)
    path = tmp_path / 'short.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_ctrl_c_mid_run_stops_every_node_and_leaves_a_readable_bag(tmp_path):
    bag = tmp_path / 'bag'
    log = tmp_path / 'bringup.log'
    with open(log, 'w') as out:
        # SIGINT at its default in the child: a test run started in the background (a shell's
        # '&') ignores SIGINT, and Python then installs no Ctrl-C handler in what it starts
        proc = subprocess.Popen([executable('bringup'), '--bag', str(bag)], stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        deadline = time.monotonic() + 60
        while 'starting at t = 0' not in log.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        time.sleep(3.0)
        proc.send_signal(signal.SIGINT)          # what Ctrl-C in the terminal sends
        assert proc.wait(timeout=60) == 130, log.read_text()
    text = log.read_text()
    assert 'Ctrl-C: stopping every node' in text and f'bag: {bag}' in text
    data = read_bag(bag, require=('/joint_states', '/motor_commands'))
    n = data.counts['/joint_states']
    assert 100 < n < 10_001                      # stopped part-way
    assert abs(data.counts['/motor_commands'] - n) <= 1
    assert read_mcap_independent(bag) == {t: c for t, c in data.counts.items() if c}
    assert np.all(np.diff(data.joint_states.stamp) > 0)


def test_realtime_mode_runs_at_the_configured_rate(tmp_path):
    bag = tmp_path / 'bag'
    proc = run_command([executable('bringup'), '--bag', str(bag), '--mode', 'realtime',
                        '--fail', 'none', '--params-file',
                        str(short_config(tmp_path, duration_s=3.0))],
                       timeout=120, log=tmp_path / 'bringup.log')
    assert proc.returncode == 0
    data = read_bag(bag, require=('/joint_states', '/motor_commands'))
    stamps = data.joint_states.stamp
    assert stamps.shape == (3001,) and np.allclose(np.diff(stamps), 1e-3)
    assert np.all(np.isfinite(data.joint_states.position))
    # Realtime: each period holds the latest command; a controller that falls behind answers
    # fewer samples (how many is the benchmark's business), but every command it sent is in
    # the bag, and each answers a sample the plant published.
    text = (tmp_path / 'bringup.log').read_text()
    answered = int(re.search(r'answered (\d+) sample', text).group(1))
    assert answered > 0 and data.counts['/motor_commands'] == answered
    assert set(data.motor_commands.stamp) <= set(stamps)
    assert 'realtime plant' in text and re.search(r'\d+ period\(s\) missed', text)


def test_scheduled_failure_and_restore(tmp_path):
    """The fault injector's schedule parameter: fail at 0.5 s, restore at 1.5 s."""
    config = short_config(tmp_path, duration_s=2.0)
    data = yaml.safe_load(config.read_text())
    data['fault_injector']['ros__parameters']['schedule'] = \
        'fail joint1 2 0.5; restore joint1 2 1.5'
    config.write_text(yaml.safe_dump(data))
    bag = tmp_path / 'bag'
    proc = run_command([executable('bringup'), '--bag', str(bag), '--fail', 'none',
                        '--params-file', str(config)], timeout=120, log=tmp_path / 'log')
    assert proc.returncode == 0
    data = read_bag(bag, require=('/motor_states', '/fault_events'))
    assert [(f.stamp_s, f.actuator, f.kind, f.source) for f in data.fault_events] == \
        [(0.5, 2, FAILED, 'schedule'), (1.5, 2, RESTORED, 'schedule')]
    ms = data.motor_states
    tau2 = ms.effort[:, ms.names.index('joint1_motor2')]
    failed = (ms.stamp > 0.5) & (ms.stamp <= 1.5)
    assert np.all(tau2[failed] == 0.0)
    assert np.count_nonzero(tau2[ms.stamp > 1.5]) == np.count_nonzero(ms.stamp > 1.5)


def test_wait_modes_change_the_speed_not_the_run(tmp_path):
    """RLFJ_WAIT: the plant and the controller poll their executors (default) or sleep in
    them ('block'); either way the lockstep run is the offline run, and every node ends as
    usual. Only the loop's two ends poll."""
    config = short_config(tmp_path, duration_s=1.0)
    trace = simulate(node_params(config, 'plant'), node_params(config, 'controller'))
    for wait, pollers in (('poll', ['controller', 'plant']), ('block', [])):
        bag = tmp_path / f'bag_{wait}'
        log = tmp_path / f'log_{wait}'
        proc = run_command([executable('bringup'), '--bag', str(bag), '--fail', 'none',
                            '--params-file', str(config)], timeout=120, log=log,
                           env={'RLFJ_WAIT': wait})
        assert proc.returncode == 0
        polling = re.findall(r'\[(\w+)\] \[INFO\].*RLFJ_WAIT=poll: polling', log.read_text())
        assert sorted(polling) == pollers, wait
        data = read_bag(bag, require=('/joint_states', '/motor_commands'))
        assert data.joint_states.position.shape == trace.q().shape
        assert np.max(np.abs(data.joint_states.position - trace.q())) <= 1e-9
