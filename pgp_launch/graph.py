"""The launcher core: start a graph's nodes, wait for them, keep them alive, stop them.

Usage::

    with Graph(load_graph_config("config/graph.yaml")) as graph:   # start + wait_ready
        ... graph.domain_id, graph.env, graph.log_dir ...
                                                                    # stop on exit
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from pgp_launch.config import RECORDER_NODE, GraphConfig
from pgp_launch.lifecycle import LifecycleManager, NodeConfigureError
from pgp_launch.process import NodeProcess, node_command, write_params_file
from pgp_launch.shm import clean_segments, segments_used_by
from pgp_ros.client import RosClient
from pgp_ros.environment import DomainLease, lease_domain_id, ros_environment

REPO_ROOT = Path(__file__).resolve().parent.parent
_POLL_S = 0.05
_SHM_SAMPLE_S = 0.5


class NodesNotReadyError(RuntimeError):
    """Some nodes never showed up in the ROS graph; ``missing`` names them."""

    def __init__(self, missing: list[str], timeout_s: float, details: dict[str, str]) -> None:
        self.missing = missing
        reasons = "; ".join(f"{n}: {details[n]}" for n in missing)
        super().__init__(
            f"nodes not ready after {timeout_s:.1f} s: {', '.join(missing)} ({reasons})"
        )


@dataclass
class _Supervision:
    """Restart bookkeeping for one node."""

    failures: int = 0  # consecutive quick deaths, for the backoff
    restarts: int = 0  # total restarts, for the message
    restart_at: float | None = None
    last_code: int | None = None


def _print(message: str) -> None:
    print(f"[launcher] {message}", file=sys.stderr, flush=True)


class _BringUps:
    """The managed nodes' bring-ups of one wait_ready, each in its own thread, started
    when its node appears and the nodes it is configured after are active; raise_first
    gives the first failure in graph order."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph
        self.managed = [name for name, proc in graph.processes.items() if proc.spec.managed]
        self.threads: dict[str, threading.Thread] = {}
        self.errors: dict[str, NodeConfigureError] = {}
        self.present: set[str] = set()
        self.active: set[str] = set()
        self.lock = threading.Lock()

    def start(self, present: list[str]) -> None:
        with self.lock:
            self.present.update(present)
            for name in self.managed:
                after = self.graph.processes[name].spec.configure_after
                if name in self.present and name not in self.threads and \
                        all(a in self.active for a in after):
                    self.threads[name] = threading.Thread(
                        target=self._bring_up, args=(name,), name=f"bring-up-{name}")
                    self.threads[name].start()

    def _bring_up(self, name: str) -> None:
        graph = self.graph
        try:
            graph._lifecycle.bring_up(name, graph.config.configure_timeout_s)
        except NodeConfigureError as err:
            self.errors[name] = err
            graph._announce(f"{err}; see {graph.processes[name].log_path}")
        except Exception as err:  # a dead thread must not read as "up"
            self.errors[name] = NodeConfigureError(
                name, f"the launcher's bring-up failed: {type(err).__name__}: {err}")
            graph._announce(str(self.errors[name]))
        else:
            graph._announce(f"{name} configured and active")
            with self.lock:
                self.active.add(name)
            self.start([])

    def join(self) -> None:
        """Wait for every bring-up, those started by another's end included (a node
        whose prerequisite failed is never configured: raise_first names the failure)."""
        while True:
            with self.lock:
                running = [t for t in self.threads.values() if t.is_alive()]
            if not running:
                return
            for thread in running:
                thread.join()

    def raise_first(self) -> None:
        if self.errors:
            raise next(self.errors[n] for n in self.managed if n in self.errors)


class Graph:
    """A running node graph on a private ROS domain, one process per node."""

    def __init__(
        self,
        config: GraphConfig,
        log_root: Path | None = None,
        extra_env: dict[str, str] | None = None,
        announce: Callable[[str], None] = _print,
        bag_path: Path | None = None,
    ) -> None:
        """``bag_path``: the recording's exact folder (default ``<record.output>/<run id>``)."""
        self.config = config
        self._announce = announce
        self._extra_env = extra_env or {}
        self._log_root = log_root if log_root is not None else config.log_root
        self._lease: DomainLease | None = None
        self._probe: RosClient | None = None
        self._lifecycle: LifecycleManager | None = None
        self.processes: dict[str, NodeProcess] = {}
        self._state: dict[str, _Supervision] = {}
        self._segments: set[str] = set()
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._supervisor: threading.Thread | None = None
        self.log_dir = Path()
        self._bag_path = bag_path
        self.bag_path: Path | None = None
        self.env: dict[str, str] = {}

    @property
    def domain_id(self) -> int:
        """The ROS_DOMAIN_ID this graph runs on."""
        assert self._lease is not None, "graph not started"
        return self._lease.domain_id

    def start(self) -> Graph:
        """Lease a domain, write params files, start every process and the supervisor.

        Children get SIGTERM when the thread that started them ends (PR_SET_PDEATHSIG, so
        a crashed launcher leaves no orphans): call this from a thread that outlives the
        graph, such as the main thread.
        """
        self._lease = lease_domain_id()
        run_id = f"{datetime.now():%Y%m%d-%H%M%S}-d{self._lease.domain_id}"
        self.log_dir = (self._log_root / run_id).resolve()
        self.env = ros_environment(self._lease.domain_id, self.log_dir / "ros")
        self.env.update(self._extra_env)
        specs = list(self.config.nodes)
        if self.config.record.enable:
            self.bag_path = (self._bag_path or self.config.record.output / run_id).resolve()
            # First, so that it is subscribing by the time the others publish.
            specs.insert(0, self.config.recorder_spec(self.bag_path))
        for spec in specs:
            params = self.config.node_parameters(spec)
            params_file = (
                write_params_file(self.log_dir / "params" / f"{spec.name}.yaml", spec.name, params)
                if params
                else None
            )
            self.processes[spec.name] = NodeProcess(
                spec, node_command(spec, params_file), self.env,
                self.log_dir / f"{spec.name}.log", REPO_ROOT,
            )
            self._state[spec.name] = _Supervision()
        self._announce(f"domain {self.domain_id}, logs in {self.log_dir}")
        try:
            self._probe = RosClient(self.domain_id, f"pgp_launcher_{os.getpid()}", self.env)
            if any(spec.managed for spec in specs):
                self._lifecycle = LifecycleManager(self.domain_id, self.env)
            for proc in self.processes.values():
                proc.start()
        except BaseException:
            self.stop()
            raise
        self._supervisor = threading.Thread(target=self._supervise, name="launcher", daemon=True)
        self._supervisor.start()
        return self

    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Block until every node's name is in the graph and every managed node is active,
        else raise NodesNotReadyError (or NodeConfigureError naming the managed node that
        failed and why).

        A managed node is configured and activated as soon as its own name appears, in a
        thread of its own, while the others still start: the planner's configure (models,
        warm workers) is the longest step of a start and need not wait for the slowest
        import. A node that exited and is not respawned fails at once instead of at the
        timeout.
        """
        assert self._probe is not None, "graph not started"
        timeout_s = self.config.ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        bring_ups = _BringUps(self)
        try:
            while True:
                missing = self._probe.missing(self.processes)
                bring_ups.start([n for n in self.processes if n not in missing])
                if not missing:
                    break
                dead = [n for n in missing if self._gave_up(n)]
                if dead or time.monotonic() >= deadline:
                    names = dead or missing
                    raise NodesNotReadyError(names, timeout_s,
                                             {n: self._why(n) for n in names})
                time.sleep(_POLL_S)
        finally:
            bring_ups.join()
        bring_ups.raise_first()
        self._announce(f"ready: {', '.join(self.processes)}")

    def _bring_up_restarted(self, name: str) -> None:
        """In a thread of its own: a restarted managed node is configured and activated
        again (the supervisor goes on watching the others meanwhile)."""
        manager = self._lifecycle
        try:
            manager.bring_up(name, self.config.configure_timeout_s)
        except NodeConfigureError as err:
            if not self._stopping.is_set():
                self._announce(f"{err}; see {self.processes[name].log_path}")
        except Exception:  # the graph stopped (and closed the manager) meanwhile
            if not self._stopping.is_set():
                raise
        else:
            self._announce(f"{name} restarted, configured and active")

    def _gave_up(self, name: str) -> bool:
        proc = self.processes[name]
        return not proc.spec.respawn and proc.returncode() is not None

    def _why(self, name: str) -> str:
        proc, state = self.processes[name], self._state[name]
        code = proc.returncode()
        if code is not None or state.restarts:
            status = f"exited with code {code if code is not None else state.last_code}"
            status += f" after {state.restarts} restart(s)" if state.restarts else ""
        else:
            status = "running but not in the graph"
        return f"{status}, see {proc.log_path}"

    def _supervise(self) -> None:
        """Restart dead nodes with backoff and note which DDS segments the run uses."""
        next_sample = 0.0
        while not self._stopping.wait(_POLL_S):
            now = time.monotonic()
            if now >= next_sample:
                self._sample_segments()
                next_sample = now + _SHM_SAMPLE_S
            with self._lock:
                if self._stopping.is_set():
                    return
                for name, proc in self.processes.items():
                    self._check(name, proc, now)

    def _check(self, name: str, proc: NodeProcess, now: float) -> None:
        state = self._state[name]
        if state.restart_at is not None:
            if now >= state.restart_at:
                state.restart_at = None
                # The dead process's segments (nobody holds their locks now) go first: a
                # restarted node that attaches to a stale port segment can hear nothing.
                clean_segments(self._segments)
                proc.start()
                if proc.spec.managed:
                    threading.Thread(target=self._bring_up_restarted, args=(name,),
                                     name=f"bring-up-{name}", daemon=True).start()
            return
        code = proc.returncode()
        if code is None:
            return
        if not proc.spec.respawn:
            if state.last_code is None:
                state.last_code = code
                self._announce(f"{name} exited with code {code}; not restarted (respawn: false)")
            return
        policy = self.config.restart
        state.failures = 1 if now - proc.started_at >= policy.reset_after_s else state.failures + 1
        state.restarts += 1
        state.last_code = code
        delay = policy.delay(state.failures)
        state.restart_at = now + delay
        self._announce(
            f"{name} exited with code {code}; restarting in {delay:.1f} s "
            f"(restart {state.restarts})"
        )

    def _sample_segments(self) -> None:
        pids = [p.pid for p in self.processes.values() if p.pid is not None]
        self._segments |= segments_used_by([os.getpid(), *pids])

    def stop(self) -> None:
        """Stop every process (SIGTERM, then SIGKILL after the grace period) and clean up.

        Nodes go first and the recorder last, so the bag holds the graph's final messages.
        Idempotent.
        """
        self._stopping.set()
        if self._supervisor is not None and self._supervisor is not threading.current_thread():
            self._supervisor.join()
        with self._lock:
            self._sample_segments()
            nodes = [p for n, p in self.processes.items() if n != RECORDER_NODE]
            recorder = [p for n, p in self.processes.items() if n == RECORDER_NODE]
            for group in (nodes, recorder):
                self._terminate(group)
            if self._probe is not None:
                self._probe.close()
                self._probe = None
            if self._lifecycle is not None:
                self._lifecycle.close()
                self._lifecycle = None
            removed = clean_segments(self._segments)
            if removed:
                self._announce(f"removed {len(removed)} shared-memory segment(s) left by the run")
            self._segments.clear()
            if self._lease is not None:
                self._lease.release()

    def _terminate(self, procs: list[NodeProcess]) -> None:
        for proc in procs:
            proc.signal_group(signal.SIGTERM)
        deadline = time.monotonic() + self.config.stop_timeout_s
        for proc in procs:
            if not proc.wait(deadline - time.monotonic()):
                self._announce(f"{proc.spec.name} ignored SIGTERM; killing it")
            # Also reaches anything the node forked that outlived it.
            proc.signal_group(signal.SIGKILL)
            proc.wait(1.0)
            proc.close_log(f"stopped, exit code {proc.returncode()}")

    def __enter__(self) -> Graph:
        self.start()
        try:
            self.wait_ready()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
