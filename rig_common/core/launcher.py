"""Start a graph of nodes as separate processes and stop them all cleanly (no ROS import).

What `ros2 launch` does for the experiments, for a plain venv: each node runs as
`python -m <module> --ros-args ...` with the same interpreter, its output goes to a log file
(and, with `echo`, to the terminal). The graph ends when its main process exits (the bridge,
once the experiment's duration is over), when a process fails, on a wall-clock limit, or on
Ctrl-C / SIGTERM; then every other process gets SIGINT, and SIGTERM / SIGKILL if it lingers.
"""

from __future__ import annotations

import contextlib
import os
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rig_common.core.cpu_steal import StealMeter

# SCHED_FIFO priority a node process asks for (rig_common.ros.ros_node.apply_realtime_priority).
RT_PRIORITY_ENV = "RIG_RT_PRIORITY"
# A node killed with SIGKILL leaves its Fast DDS shared-memory port behind. Restarted at once,
# the new process takes the same port number, finds the port a zombie and recreates it, and the
# processes still running can go on writing into the old segment, so it never hears them (Fast
# DDS 2.14, eProsima/Fast-DDS issue 5053 / pull request 4728): here 1 restart in 6 to 10, 2 s
# after the kill. The survivors' port health check (1 s timeout once the dead port fills) has
# to run first.
RESTART_DELAY_S = 5.0
RESPAWN_DELAY_S = RESTART_DELAY_S  # a node with `respawn` (the recorder), for the same reason
MAX_RESPAWNS = 3


def clean_dead_shared_memory() -> bool:
    """`fastdds shm clean`: remove the shared-memory ports and segments of dead Fast DDS
    processes (their lock files are free). A process killed with SIGKILL leaves them behind,
    messages still queued in them; a new process that got the same port number (they are
    numbered from 7000 up on the whole machine, whatever the domain) was seen to receive those
    stale messages of another, dead graph. Safe beside live graphs. False if fastdds is absent."""
    exe = shutil.which("fastdds") or shutil.which("fastdds", path=str(Path(sys.prefix) / "bin"))
    if exe is None:
        return False
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        subprocess.run([exe, "shm", "clean"], capture_output=True, timeout=30, check=False)
    return True


@dataclass
class NodeProcess:
    """One node to start: module to run and its ROS arguments."""

    name: str
    module: str
    params_file: Path | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    remaps: Sequence[str] = ()
    args: Sequence[str] = ()  # the module's own arguments, before --ros-args
    prefix: Sequence[str] = ()  # a wrapper, e.g. ("ip", "netns", "exec", "host_a")
    env: Mapping[str, str] = field(default_factory=dict)  # on top of the graph's
    # On top of env when started again (ProcessGraph.restart): the build gives UDP only, no
    # shared memory (docs/reliability.md, "controller restarted").
    restart_env: Mapping[str, str] = field(default_factory=dict)
    # Started again when it dies, the graph going on (the recorder: a logger's crash must not
    # stop the control loop), at most MAX_RESPAWNS times.
    respawn: bool = False

    def command(self) -> list[str]:
        cmd = [*self.prefix, sys.executable, "-m", self.module, *self.args, "--ros-args"]
        cmd += ["-r", f"__node:={self.name}"]
        if self.params_file is not None:
            cmd += ["--params-file", str(self.params_file)]
        for key, value in self.overrides.items():
            cmd += ["-p", f"{key}:={_yaml_value(value)}"]
        for remap in self.remaps:
            cmd += ["-r", remap]
        return cmd


def _yaml_value(value: Any) -> str:
    if isinstance(value, tuple):
        value = list(value)
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def _children_cpu() -> float:
    """CPU seconds of this process's reaped children (the graph's, once they have exited)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


@dataclass
class GraphResult:
    returncodes: dict[str, int | None]
    reason: str
    wall_time: float
    cpu_time: float = float("nan")  # user + system s of all the graph's processes
    steal: float | None = None  # share of the CPU time the hypervisor took (cpu_steal.py)

    @property
    def ok(self) -> bool:
        return self.reason in ("finished", "duration") and all(
            rc in (0, -signal.SIGINT, 130) for rc in self.returncodes.values()
        )


class ProcessGraph:
    """Processes started in order; `run()` blocks until the graph ends and everything exited."""

    def __init__(
        self,
        nodes: Sequence[NodeProcess],
        log_dir: Path,
        *,
        main: str | None = None,
        echo: bool = False,
        env: Mapping[str, str] | None = None,
    ) -> None:
        self.nodes = list(nodes)
        self.log_dir = Path(log_dir)
        self.main = main
        self.echo = echo
        self.env = dict(os.environ if env is None else env)
        self.procs: dict[str, subprocess.Popen] = {}
        self._stop = threading.Event()
        self._stop_reason = "interrupted"
        self.restarts: dict[str, int] = {}
        self._steal: StealMeter | None = None  # from start()

    def start(self, settle_s: float = 0.0) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._cpu0 = _children_cpu()
        self._steal = StealMeter()
        clean_dead_shared_memory()
        for node in self.nodes:
            self._spawn(node, f"{node.name}.log")
            if settle_s:
                time.sleep(settle_s)

    def restart(self, name: str, delay_s: float = RESTART_DELAY_S) -> subprocess.Popen:
        """Start node `name` again after it died: wait delay_s (see RESTART_DELAY_S), then
        start it, logging to <name>.restarted[.N].log."""
        if self.procs[name].poll() is None:
            raise RuntimeError(f"{name} is still running")
        time.sleep(delay_s)
        clean_dead_shared_memory()
        n = self.restarts[name] = self.restarts.get(name, 0) + 1
        suffix = "restarted" if n == 1 else f"restarted.{n}"
        node = next(x for x in self.nodes if x.name == name)
        return self._spawn(node, f"{name}.{suffix}.log", {**node.env, **node.restart_env})

    def _respawned(self, name: str, after_s: float) -> bool:
        """Whether node `name`, which died, was started again (its `respawn`)."""
        node = next(x for x in self.nodes if x.name == name)
        if not node.respawn or self.restarts.get(name, 0) >= MAX_RESPAWNS:
            return False
        rc = self.procs[name].returncode
        self.restart(name, delay_s=RESPAWN_DELAY_S)
        print(
            f"[launcher] {name} exited with {rc} after {after_s:.1f} s: respawned "
            f"({self.restarts[name]} of at most {MAX_RESPAWNS}); the graph goes on",
            file=sys.stderr,
        )
        return True

    def _spawn(
        self, node: NodeProcess, log_name: str, env: Mapping[str, str] | None = None
    ) -> subprocess.Popen:
        log = open(self.log_dir / log_name, "wb")  # noqa: SIM115 - closed by the child
        proc = self.procs[node.name] = subprocess.Popen(
            node.command(),
            stdout=None if self.echo else log,
            stderr=subprocess.STDOUT if not self.echo else None,
            env={**self.env, **(node.env if env is None else env)},
            start_new_session=True,  # Ctrl-C reaches us only; we forward it in order
        )
        log.close()
        return proc

    def request_stop(self, reason: str = "interrupted") -> None:
        self._stop_reason = reason
        self._stop.set()

    def run(self, timeout_s: float | None = None, grace_s: float = 10.0) -> GraphResult:
        """Wait for the end of the graph, then stop every process; returns their exit codes."""
        t0 = time.monotonic()
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, lambda *_: self.request_stop("interrupted"))
        reason = "interrupted"
        try:
            while not self._stop.is_set():
                if self.main is not None and self.procs[self.main].poll() is not None:
                    rc = self.procs[self.main].returncode
                    reason = "finished" if rc == 0 else f"{self.main} exited with {rc}"
                    break
                failed = [n for n, p in self.procs.items() if p.poll() not in (None, 0)]
                failed = [n for n in failed if not self._respawned(n, time.monotonic() - t0)]
                if failed:
                    reason = f"{failed[0]} exited with {self.procs[failed[0]].returncode}"
                    break
                if timeout_s is not None and time.monotonic() - t0 > timeout_s:
                    reason = "duration" if self.main is None else "wall-clock limit reached"
                    break
                self._stop.wait(0.05)
            else:
                reason = self._stop_reason
            self.stop(grace_s)
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return GraphResult(
            {n: p.returncode for n, p in self.procs.items()},
            reason,
            time.monotonic() - t0,
            _children_cpu() - getattr(self, "_cpu0", 0.0),
            self._steal.share() if self._steal is not None else None,
        )

    def stop(self, grace_s: float = 10.0) -> None:
        """SIGINT to all (reverse start order), then SIGTERM, then SIGKILL, each after grace_s."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in reversed(list(self.procs.values())) if p.poll() is None]
            if not alive:
                return
            for p in alive:
                with contextlib.suppress(ProcessLookupError):
                    p.send_signal(sig)
            deadline = time.monotonic() + grace_s
            for p in alive:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    p.wait(max(0.0, deadline - time.monotonic()))
