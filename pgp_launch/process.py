"""One node as a child process: its command line, params file, log file and signals.

Each child is the leader of its own process group, so stopping it also stops whatever it
forked, and a Ctrl-C typed at the launcher's terminal reaches only the launcher, which
then stops the children in order.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import yaml

from pgp_launch.config import NodeSpec

_PR_SET_PDEATHSIG = 1
_LIBC = ctypes.CDLL(None, use_errno=True)


def _child_setup(nice: int) -> Callable[[], None]:
    """What the child runs before exec: get SIGTERM if the launcher dies without cleaning
    up, and lower its priority by nice (two system calls, safe between fork and exec)."""

    def setup() -> None:
        _LIBC.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        if nice:
            os.nice(nice)

    return setup


def write_params_file(path: Path, node_name: str, parameters: dict[str, Any]) -> Path:
    """Write ``{node_name: {ros__parameters: parameters}}`` as ROS expects it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({node_name: {"ros__parameters": parameters}}, sort_keys=True))
    return path


def node_command(spec: NodeSpec, params_file: Path | None) -> list[str]:
    """``python -m module [args] --ros-args -r __node:=name [--params-file f]``."""
    command = [sys.executable, "-m", spec.module, *spec.args, "--ros-args", "-r",
               f"__node:={spec.name}"]
    if params_file is not None:
        command += ["--params-file", str(params_file)]
    return command


class NodeProcess:
    """A node's process, started again on demand; output appended to ``log_path``."""

    def __init__(
        self,
        spec: NodeSpec,
        command: list[str],
        env: dict[str, str],
        log_path: Path,
        cwd: Path,
    ) -> None:
        self.spec = spec
        self.command = command
        self.env = {**env, **spec.env}
        self.log_path = log_path
        self.cwd = cwd
        self.popen: subprocess.Popen[bytes] | None = None
        self.started_at = 0.0
        self.starts = 0
        self._log: IO[bytes] | None = None

    @property
    def pid(self) -> int | None:
        """The current process id, or None before the first start."""
        return self.popen.pid if self.popen else None

    def start(self) -> None:
        """Start (or start again) the process; output goes to the node's log file."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        if self._log is None:
            self._log = self.log_path.open("ab")
        self.starts += 1
        self._log.write(f"[launcher] start {self.starts}: {' '.join(self.command)}\n".encode())
        self._log.flush()
        self.popen = subprocess.Popen(
            self.command,
            env=self.env,
            cwd=self.cwd,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            preexec_fn=_child_setup(self.spec.nice),
        )
        self.started_at = time.monotonic()

    def returncode(self) -> int | None:
        """The exit code if the process has ended (negative: killed by that signal)."""
        return self.popen.poll() if self.popen else None

    def alive(self) -> bool:
        """True while the current process runs."""
        return self.popen is not None and self.popen.poll() is None

    def signal_group(self, sig: int) -> None:
        """Send ``sig`` to the process group; gone groups are ignored."""
        if self.popen is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.popen.pid, sig)

    def wait(self, timeout_s: float) -> bool:
        """Wait for the process to end; True if it did within ``timeout_s``."""
        if self.popen is None:
            return True
        try:
            self.popen.wait(timeout=max(0.0, timeout_s))
        except subprocess.TimeoutExpired:
            return False
        return True

    def close_log(self, note: str) -> None:
        """Append ``note`` and close the log file."""
        if self._log is not None:
            self._log.write(f"[launcher] {note}\n".encode())
            self._log.close()
            self._log = None
