"""The installed layout `ros2 run` relies on, for this build and for a build done as a user does.

A user clones the repository into a workspace's src/ and runs colcon there (README, "On a ROS 2
Jazzy install"). colcon does not look for packages below a package (the root package.xml), so
rlfj_msgs is named with --base-paths; the second test builds exactly that way from the
repository's tracked files and checks what lands where.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

EXECUTABLES = ('controller', 'plant', 'fault_injector', 'recorder', 'bringup', 'simulate')


def check_layout(install: Path) -> None:
    ctl, msgs = install / 'rlfj_control', install / 'rlfj_msgs'
    for exe in EXECUTABLES:
        path = ctl / 'lib' / 'rlfj_control' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (ctl / 'share/ament_index/resource_index/packages/rlfj_control').is_file()
    assert (ctl / 'share/rlfj_control/package.xml').is_file()
    assert (ctl / 'share/rlfj_control/config/paper.yaml').is_file()
    assert (msgs / 'share/ament_index/resource_index/packages/rlfj_msgs').is_file()
    assert (msgs / 'share/ament_index/resource_index/rosidl_interfaces/rlfj_msgs').is_file()
    for name in ('MotorCommand', 'ControllerState', 'FaultEvent'):
        assert (msgs / f'share/rlfj_msgs/msg/{name}.msg').is_file()
    assert (msgs / 'share/rlfj_msgs/srv/ActuatorFault.srv').is_file()


def test_this_build_has_the_ros2_run_layout():
    check_layout(ROOT / 'install')


def tracked_files() -> list[str]:
    out = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def test_user_workspace_build(tmp_path):
    """Clone-like copy into ws/src/rlfj, colcon build as README says, run an installed exe."""
    src = tmp_path / 'ws' / 'src' / 'rlfj'
    for f in tracked_files():
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    venv = Path(sys.prefix)
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE',
                        'COLCON_PREFIX_PATH')}
    env.update(AMENT_PREFIX_PATH=str(venv), CMAKE_PREFIX_PATH=str(venv),
               PATH=f"{venv / 'bin'}:{env['PATH']}")
    ws = tmp_path / 'ws'
    build = subprocess.run(
        ['colcon', 'build', '--base-paths', 'src', 'src/rlfj/rlfj_msgs',
         '--cmake-args', '-DBUILD_TESTING=OFF', f'-DPython3_EXECUTABLE={venv}/bin/python'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert 'Finished <<< rlfj_msgs' in build.stdout and 'Finished <<< rlfj_control' in build.stdout
    check_layout(ws / 'install')
    run = subprocess.run(
        ['bash', '-c', 'set +u; source install/setup.bash; '
         'python -c "from rlfj_msgs.msg import MotorCommand; '
         'from ament_index_python.packages import get_package_prefix as p; '
         'print(p(\'rlfj_control\'))" && '
         'install/rlfj_control/lib/rlfj_control/simulate --params-file '
         'install/rlfj_control/share/rlfj_control/config/paper.yaml'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert str(ws / 'install' / 'rlfj_control') in run.stdout
    assert 'simulated 10 s offline' in run.stdout
