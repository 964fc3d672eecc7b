"""Whether two runs of an experiment are the same run: every bag of both (the recording and each
node's in-process log), topic by topic, message by message, compared field by field after
deserialization with rclpy (the ROS side's own reader): the raw bytes of one message can differ
in padding that Fast CDR leaves unset, and rosbags refuses the trailing padding that Fast CDR
writes after some messages (trajectory_msgs/JointTrajectory).
/parameter_events and /diagnostics are left out: they carry the wall-clock side (start-up
order, timing).

    python -m rig_common.analysis.same_run RUN_A RUN_B     # exit 0: the same; 1: they differ
    python -m rig_common.analysis.same_run --prefix LONG SHORT   # SHORT is LONG's beginning

With --prefix, the shorter run (a lockstep run of the same experiment with a shorter duration)
must be the other's first messages, topic by topic.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

SKIP = ("/parameter_events", "/diagnostics")


def bag_messages(bag: Path) -> dict[str, list[tuple]]:
    """topic -> its messages in order, each as nested tuples of its fields' values."""
    from rclpy.serialization import deserialize_message

    from rig_common.bag.reader import read_messages
    from rig_common.ros.recorder_node import msg_class

    out: dict[str, list[tuple]] = {}
    classes: dict[str, type] = {}
    for topic, msgtype, _log, _pub, data in read_messages(bag):
        if topic in SKIP:
            continue
        cls = classes.get(msgtype) or classes.setdefault(msgtype, msg_class(msgtype))
        out.setdefault(topic, []).append(_plain(deserialize_message(bytes(data), cls)))
    return out


def _plain(value: object) -> object:
    """A message as nested tuples of its fields; numeric arrays as their bytes."""
    fields = getattr(value, "get_fields_and_field_types", None)
    if fields is not None:
        return tuple(_plain(getattr(value, name)) for name in fields())
    if isinstance(value, np.ndarray) or hasattr(value, "tobytes"):
        return np.asarray(value).tobytes()
    if isinstance(value, (list, tuple)):
        return tuple(_plain(v) for v in value)
    return value


def run_bags(run: Path) -> list[str]:
    """The bags of a run directory: recording/ and each node's log (a metadata.yaml each)."""
    return sorted(p.parent.name for p in Path(run).glob("*/metadata.yaml"))


def differences(a: Path, b: Path, prefix: bool = False) -> tuple[list[str], list[str]]:
    """(what is the same, what differs), one line per bag and topic; `prefix`: compare each
    topic's messages as far as the shorter run has them."""
    same, differ = [], []
    bags_a, bags_b = run_bags(a), run_bags(b)
    for bag in sorted(set(bags_a) ^ set(bags_b)):
        differ.append(f"{bag}: only in {'the first' if bag in bags_a else 'the second'} run")
    for bag in sorted(set(bags_a) & set(bags_b)):
        ma, mb = bag_messages(Path(a) / bag), bag_messages(Path(b) / bag)
        for topic in sorted(set(ma) | set(mb)):
            xa, xb = ma.get(topic, []), mb.get(topic, [])
            if prefix and xa and xb:
                n = min(len(xa), len(xb))
                if xa[:n] == xb[:n]:
                    same.append(f"{bag} {topic}: the first {n} messages identical")
                    continue
                xa, xb = xa[:n], xb[:n]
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
    prefix = "--prefix" in args
    args = [a for a in args if a != "--prefix"]
    if len(args) != 2:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    same, differ = differences(Path(args[0]), Path(args[1]), prefix)
    for line in same:
        print(f"  same     {line}")
    for line in differ:
        print(f"  DIFFERS  {line}")
    verdict = "different runs"
    if not differ and same:
        verdict = "the same run, as far as the shorter goes" if prefix else "the same run"
    print(f"{args[0]} and {args[1]}: {verdict}")
    return 0 if not differ and same else 1


if __name__ == "__main__":
    raise SystemExit(main())
