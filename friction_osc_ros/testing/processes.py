"""Executables in their own process group, always reaped, on their own ROS graph.

The runner's, the tests' and the benchmarks' node processes.
"""
import os
import signal
import subprocess
import sys
from typing import Any, IO, Optional, Sequence, Union


def isolate_ros_graph(domain: Optional[int] = None) -> int:
    """Put this process and its children on their own ROS graph; returns the domain.

    A ROS domain (`domain`, else one in 100-199 from the pid), discovery on this host only, the
    venv's ament index. Call before rclpy is imported.
    """
    domain = 100 + os.getpid() % 100 if domain is None else domain
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    os.environ['PYTHONUNBUFFERED'] = '1'
    return domain


def stop_group(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    """SIGINT to `proc`'s process group, SIGKILL after `timeout` s; its exit code."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            return proc.wait(timeout)
        except (subprocess.TimeoutExpired, ProcessLookupError):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            return proc.wait()
    return proc.returncode


def ros_arguments(params: dict[str, Any]) -> list[str]:
    """`--ros-args -p name:=value ...` of `params` (booleans as true/false)."""
    out = ['--ros-args']
    for name, value in params.items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        out += ['-p', f'{name}:={value}']
    return out


class NodeProcess:
    """A package executable (`python -m module`) in its own process group.

    `stop()` always reaps it; its output goes to `log_path` (read back with `output()`).
    """

    def __init__(self, module: str, params: dict[str, Any], args: Sequence[str] = (),
                 log_path: Union[None, str, os.PathLike] = None,
                 cwd: Optional[str] = None) -> None:
        cmd = [sys.executable, '-m', module, *args, *ros_arguments(params)]
        self.log_path = log_path
        self._log: Union[int, IO[str]] = open(log_path, 'w') if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True, cwd=cwd)

    def signal(self, sig: int) -> None:
        """Send `sig` to the process group (if it still runs)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)

    def stop(self, timeout: float = 5.0) -> int:
        """Stop it (SIGINT, then SIGKILL) and return its exit code."""
        rc = stop_group(self.proc, timeout)
        if not isinstance(self._log, int):
            self._log.close()
        return rc

    def output(self) -> str:
        """What it printed so far."""
        if not self.log_path:
            return ''
        with open(self.log_path) as f:
            return f.read()
