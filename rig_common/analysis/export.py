"""Any topic of a bag as a pandas DataFrame or CSV, for users' own analysis.

Columns: `log_time_ns`, `publish_time_ns`, `t` (s from the topic's first message), then every
numeric field (dotted paths; arrays as `field[i]`). Named-signal topics (sensor_msgs/JointState
whose `name` lists signals) get one column per signal name instead (`tau.1`, `e_p.x`, ...), as
do joint states (`position.<joint>`, `velocity.<joint>`, `effort.<joint>`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.analysis.progress import progress
from rig_common.bag.info import bag_info
from rig_common.bag.reader import BagReadError, decode, read_messages

JOINT_STATE = "sensor_msgs/msg/JointState"


def _flatten(msg: Any, prefix: str, out: dict[str, Any]) -> None:
    for name in getattr(msg, "__dataclass_fields__", {}):
        if name.startswith("__"):
            continue
        value = getattr(msg, name)
        key = prefix + name
        if isinstance(value, (bool, int, float, str, np.number)):
            out[key] = value.item() if isinstance(value, np.generic) else value
        elif isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            for i, v in enumerate(value.tolist()):
                out[f"{key}[{i}]"] = v
        elif hasattr(value, "__dataclass_fields__"):
            _flatten(value, key + ".", out)
        elif isinstance(value, list) and value and isinstance(value[0], str):
            out[key] = " ".join(value)


def _row(msgtype: str, msg: Any) -> dict[str, Any]:
    row: dict[str, Any] = {}
    if msgtype == JOINT_STATE:
        stamp = msg.header.stamp
        row["header.stamp_ns"] = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
        names = list(msg.name)
        signals = len(msg.velocity) == 0 and len(msg.effort) == 0
        for field in ("position", "velocity", "effort"):
            values = getattr(msg, field).tolist()
            for n, v in zip(names, values, strict=False):
                row[n if signals and field == "position" else f"{field}.{n}"] = v
        return row
    _flatten(msg, "", row)
    if "header.stamp.sec" in row:
        row["header.stamp_ns"] = row.pop("header.stamp.sec") * 1_000_000_000 + row.pop(
            "header.stamp.nanosec"
        )
    return row


def topic_dataframe(bag: str | os.PathLike[str], topic: str):
    """One topic of a bag as a pandas DataFrame (one row per message, in log-time order)."""
    import pandas as pd

    info = bag_info(bag)
    known = {t["name"]: t for t in info["topics"]}
    if topic not in known:
        raise BagReadError(Path(bag), f"no topic {topic!r} (topics: {sorted(known)})")
    rows = []
    for _, msgtype, log_ns, pub_ns, data in progress(
        read_messages(bag, [topic]), f"export {topic}", total=known[topic]["count"], unit="msg"
    ):
        row = {"log_time_ns": log_ns, "publish_time_ns": pub_ns}
        row.update(_row(msgtype, decode(msgtype, data)))
        rows.append(row)
    df = pd.DataFrame(rows)
    if len(df):
        df.insert(2, "t", (df["log_time_ns"] - df["log_time_ns"].iloc[0]) * 1e-9)
    return df


def export_csv(bag: str | os.PathLike[str], topic: str, path: str | os.PathLike[str]) -> Path:
    """Write one topic as CSV; returns the path."""
    df = topic_dataframe(bag, topic)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return path


def default_csv_name(topic: str) -> str:
    return topic.strip("/").replace("/", "_") + ".csv"
