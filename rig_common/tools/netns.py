"""Two "hosts" on one machine: network namespaces joined by a veth pair (needs root).

    python -m rig_common.tools.netns chapter2 --mode lockstep --duration 3 --output runs/netns

puts the experiment's main node (the bridge) in one namespace and the other nodes in the
other, so that every message crosses the veth link over UDP as it would between two machines
(Fast DDS is told to use UDPv4 only, since both namespaces share /dev/shm and it would otherwise
pick shared memory). Discovery is SUBNET, the project's switch for multi-host graphs. The byte
counters of the link are read before and after, to show the traffic took it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path


class NetnsUnavailable(RuntimeError):
    """This machine does not let us create network namespaces (not root, no CAP_NET_ADMIN)."""


def _ip(*args: str, ns: str | None = None) -> str:
    cmd = ["ip", *(("netns", "exec", ns, "ip") if ns else ()), *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise NetnsUnavailable(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return r.stdout


@dataclass(frozen=True)
class Hosts:
    a: str  # namespace names
    b: str
    addr_a: str
    addr_b: str
    link_a: str  # veth ends (inside their namespaces)
    link_b: str

    def prefix(self, ns: str) -> tuple[str, ...]:
        return ("ip", "netns", "exec", ns)

    def bytes_over_link(self) -> int:
        """Bytes received on host a's end of the link."""
        path = f"/sys/class/net/{self.link_a}/statistics/rx_bytes"
        r = subprocess.run(["ip", "netns", "exec", self.a, "cat", path], capture_output=True)
        return int(r.stdout.decode().strip() or 0)


@contextmanager
def two_hosts(tag: str | None = None) -> Iterator[Hosts]:
    """Create namespaces rig<tag>a / rig<tag>b, 10.77.<n>.1 and .2 on a veth pair; remove them
    on exit."""
    tag = tag or str(os.getpid() % 10000)
    net = int(tag) % 250 if tag.isdigit() else 77
    h = Hosts(f"rig{tag}a", f"rig{tag}b", f"10.77.{net}.1", f"10.77.{net}.2",
              f"rv{tag}a", f"rv{tag}b")  # fmt: skip
    try:
        _ip("netns", "add", h.a)
        _ip("netns", "add", h.b)
        _ip("link", "add", h.link_a, "type", "veth", "peer", "name", h.link_b)
        _ip("link", "set", h.link_a, "netns", h.a)
        _ip("link", "set", h.link_b, "netns", h.b)
        for ns, link, addr in ((h.a, h.link_a, h.addr_a), (h.b, h.link_b, h.addr_b)):
            _ip("addr", "add", f"{addr}/24", "dev", link, ns=ns)
            _ip("link", "set", link, "up", ns=ns)
            _ip("link", "set", "lo", "up", ns=ns)
        yield h
    finally:
        for ns in (h.a, h.b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def split_environment(env: dict[str, str]) -> dict[str, str]:
    """Discovery across the link, over UDP only."""
    env = dict(env)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.pop("ROS_STATIC_PEERS", None)
    return env


def run_split(
    experiment_name: str, output: Path, mode: str, duration: float, hosts: Hosts
) -> tuple[object, int]:
    """Run the experiment with its main node on host a and the rest on host b."""
    from rig_common.core.experiments import build_graph, get_experiment

    exp = get_experiment(experiment_name)
    graph = build_graph(exp, output, timing_mode=mode, duration=duration, discovery="subnet")
    graph.env = split_environment(graph.env)
    for node in graph.nodes:
        node.prefix = hosts.prefix(hosts.a if node.name == exp.main_node else hosts.b)
    before = hosts.bytes_over_link()
    graph.start()
    limit = duration * (1.5 if mode == "realtime" else 30.0) + 60.0
    result = graph.run(timeout_s=limit)
    return result, hosts.bytes_over_link() - before


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rig_common.tools.netns", description=__doc__)
    ap.add_argument("experiment")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--duration", type=float, default=3.0)
    ap.add_argument("--output", default="runs/netns")
    args = ap.parse_args(argv)
    try:
        with two_hosts() as hosts:
            result, nbytes = run_split(
                args.experiment, Path(args.output), args.mode, args.duration, hosts
            )
    except NetnsUnavailable as exc:
        print(f"skipped: cannot create network namespaces here ({exc})")
        return 77
    print(f"{args.experiment} {args.mode} across {hosts.a} / {hosts.b}: {result.reason}, "
          f"exit codes {result.returncodes}; {nbytes / 1e6:.1f} MB over the veth link")  # fmt: skip
    return 0 if result.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
