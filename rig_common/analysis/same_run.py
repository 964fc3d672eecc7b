"""Whether two runs of an experiment are the same run: every bag of both (the recording and each
node's in-process log), topic by topic, message by message, compared after deserialization
(the raw bytes of one message can differ in a padding byte that Fast CDR leaves unset).
/parameter_events and /diagnostics are left out: they carry the wall-clock side (start-up
order, timing).

    python -m rig_common.analysis.same_run RUN_A RUN_B     # exit 0: the same; 1: they differ
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

SKIP = ("/parameter_events", "/diagnostics")


def bag_messages(bag: Path) -> dict[str, list[tuple]]:
    """topic -> its messages in order, each as a tuple of its fields' values (rosbags)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple]] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in SKIP:
                out.setdefault(conn.topic, []).append(
                    _fields(reader.deserialize(raw, conn.msgtype))
                )
    return out


def _fields(msg: object) -> tuple:
    parts: list = []
    header = getattr(msg, "header", None)
    if header is not None:
        parts.append((header.stamp.sec, header.stamp.nanosec, header.frame_id))
    for name in ("name", "position", "velocity", "effort", "data", "joint_names"):
        if hasattr(msg, name):
            value = getattr(msg, name)
            parts.append(tuple(value) if isinstance(value, list) else np.asarray(value).tobytes())
    if hasattr(msg, "pose"):
        p, o = msg.pose.position, msg.pose.orientation
        parts.append((p.x, p.y, p.z, o.x, o.y, o.z, o.w))
    for point in getattr(msg, "points", ()):
        parts.append(tuple(np.asarray(v).tobytes() for v in (point.positions, point.velocities)))
    return tuple(parts)


def run_bags(run: Path) -> list[str]:
    """The bags of a run directory: recording/ and each node's log (a metadata.yaml each)."""
    return sorted(p.parent.name for p in Path(run).glob("*/metadata.yaml"))


def differences(a: Path, b: Path) -> tuple[list[str], list[str]]:
    """(what is the same, what differs), one line per bag and topic."""
    same, differ = [], []
    bags_a, bags_b = run_bags(a), run_bags(b)
    for bag in sorted(set(bags_a) ^ set(bags_b)):
        differ.append(f"{bag}: only in {'the first' if bag in bags_a else 'the second'} run")
    for bag in sorted(set(bags_a) & set(bags_b)):
        ma, mb = bag_messages(Path(a) / bag), bag_messages(Path(b) / bag)
        for topic in sorted(set(ma) | set(mb)):
            xa, xb = ma.get(topic, []), mb.get(topic, [])
            if xa == xb:
                same.append(f"{bag} {topic}: {len(xa)} messages identical")
                continue
            first = next(
                (i for i, (x, y) in enumerate(zip(xa, xb, strict=False)) if x != y),
                min(len(xa), len(xb)),
            )
            differ.append(
                f"{bag} {topic}: {len(xa)} and {len(xb)} messages, first differs at {first}"
            )
    return same, differ


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    same, differ = differences(Path(args[0]), Path(args[1]))
    for line in same:
        print(f"  same     {line}")
    for line in differ:
        print(f"  DIFFERS  {line}")
    verdict = "the same run" if not differ and same else "different runs"
    print(f"{args[0]} and {args[1]}: {verdict}")
    return 0 if not differ and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
