"""Foxglove layouts (JSON, "Import layout" in Foxglove) for the live view and for bags.

One Plot panel per named-signal group (`/<node>/state.position[i]`, labelled with the signal
name), a Parameters panel (the bridge's parameters: retune gains there), and a Raw Messages
panel on the commands. Built from a run's bag, so any experiment gets one; the shipped ones are
config/foxglove/<experiment>.json (`rig layout RUN -o config/foxglove/<experiment>.json`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

MAX_PLOTS = 6  # groups plotted; the first ones of the topic


def layout(
    state_topic: str,
    names: Sequence[str],
    groups: Sequence[str] | None = None,
    command_topic: str | None = None,
) -> dict[str, Any]:
    """A Foxglove layout for one named-signal topic (signals `names`, in message order)."""
    order: list[str] = []
    for n in names:
        g = n.split(".")[0]
        if g not in order:
            order.append(g)
    groups = list(groups or order[:MAX_PLOTS])
    config: dict[str, Any] = {}
    plots = []
    for k, group in enumerate(groups):
        panel = f"Plot!{k}"
        config[panel] = {
            "title": f"{state_topic}: {group}",
            "paths": [
                {
                    "value": f"{state_topic}.position[{i}]",
                    "enabled": True,
                    "label": n,
                    "timestampMethod": "headerStamp",
                }
                for i, n in enumerate(names)
                if n == group or n.startswith(group + ".")
            ],
            "showXAxisLabels": True,
            "showLegend": True,
            "followingViewWidth": 10,
        }
        plots.append(panel)
    config["Parameters!params"] = {"title": "Parameters (retune here)"}
    side = "Parameters!params"
    if command_topic:
        config["RawMessages!cmd"] = {"topicPath": command_topic, "diffEnabled": False}
        side = {"first": "Parameters!params", "second": "RawMessages!cmd", "direction": "column"}
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "first": _split(plots),
            "second": side,
            "direction": "row",
            "splitPercentage": 70,
        },
    }


def _split(panels: list[str]) -> Any:
    if len(panels) == 1:
        return panels[0]
    mid = len(panels) // 2
    return {"first": _split(panels[:mid]), "second": _split(panels[mid:]), "direction": "column"}


def layout_from_run(
    path: str | os.PathLike[str], groups: Sequence[str] | None = None
) -> dict[str, Any]:
    """The layout for a run (directory or bag): its first named-signal topic."""
    from rig_common.analysis.runs import open_run
    from rig_common.bag.info import bag_info
    from rig_common.core.signals import load_signals

    run = open_run(path)
    topics = run.named_signal_topics()
    if not topics:
        raise ValueError(f"{path}: no named-signal topic to plot")
    topic, bag = next(iter(topics.items()))
    sig = load_signals(bag, topic)
    command = None
    for b in run.bags:
        for t in bag_info(b)["topics"]:
            if t["name"].endswith("commands") and t["count"]:
                command = t["name"]
    return layout(topic, sig.names, groups, command_topic=command)


def write_layout(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path
