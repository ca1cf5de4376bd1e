"""Process figures from /proc (Linux): children, resident size, CPU time; run conditions."""
from __future__ import annotations

import os
import platform
from pathlib import Path

CLK_TCK = os.sysconf('SC_CLK_TCK')


def children(pid: int) -> list[int]:
    """Direct child processes of ``pid``."""
    out = []
    for task in Path(f'/proc/{pid}/task').glob('*'):
        try:
            out += [int(c) for c in (task / 'children').read_text().split()]
        except OSError:
            pass
    return out


def command_name(pid: int) -> str:
    """The executable's file name (argv[0] or, for python, the script after it)."""
    try:
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return ''
    words = [a.decode() for a in argv if a]
    for w in words:
        name = os.path.basename(w)
        if not name.startswith('python'):
            return name
    return os.path.basename(words[0]) if words else ''


def rss_mib(pid: int) -> float:
    """Resident set size [MiB] (VmRSS); nan when the process is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float('nan')


def cpu_s(pid: int) -> float:
    """User + system CPU time of the process so far [s]; nan when it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK
    except (OSError, IndexError):
        return float('nan')


def conditions() -> dict:
    """What the figures depend on: cores, load, Python, the ROS settings of this run."""
    return {'cores': os.cpu_count(), 'loadavg_1_5_15': [round(x, 2) for x in os.getloadavg()],
            'python': platform.python_version(), 'machine': platform.machine(),
            'rmw': os.environ.get('RMW_IMPLEMENTATION', ''),
            'ros_domain_id': os.environ.get('ROS_DOMAIN_ID', ''),
            'discovery_range': os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')}
