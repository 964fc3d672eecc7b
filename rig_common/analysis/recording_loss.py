"""What a run's recording lacks of what the bridge published, counted against the bridge's
own log (no ROS).

The graph's recorder is a DDS subscriber: starved of CPU, or with its socket full, it loses
messages. The bridge logs every measurement it publishes in process (joint states, camera poses,
contact signals; sim_bridge/bridge_node.py, `<run>/<bridge>/`), so what the recording lacks is
known exactly, topic by topic, by stamp. A real-time recorder joins after the bridge has
started publishing and stops with the graph, so only the messages stamped between the
recording's first and last count as lost.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

JOINT_STATES = "/joint_states"
PARAM_EVENTS = "/parameter_events"  # the log's own record of its parameters, not published


def topic_stamps(bag: Path, topics: Iterable[str]) -> dict[str, np.ndarray]:
    """The header stamps (ns, int64) of each of `topics` in a bag, in the bag's order (one
    pass over the bag; a topic it lacks maps to no stamps)."""
    from rig_common.bag.reader import read_messages
    from rig_common.core.stamp_gaps import leading_stamp_ns

    topics = list(topics)
    stamps: dict[str, list[int]] = {t: [] for t in topics}
    for topic, _, _, _, data in read_messages(bag, topics):
        stamps[topic].append(leading_stamp_ns(data))
    return {t: np.array(s, dtype=np.int64) for t, s in stamps.items()}


def joint_state_stamps(bag: Path) -> np.ndarray:
    """The stamps (ns, int64) of a bag's /joint_states, in the bag's order."""
    return topic_stamps(bag, [JOINT_STATES])[JOINT_STATES]


@dataclass(frozen=True)
class RecordingLoss:
    topic: str
    recorded: int  # messages in the recording
    published: int  # messages in the bridge's log
    spanned: int  # of those, stamped within the recording's first and last
    lost: int  # of those, not in the recording

    def describe(self) -> str:
        what = "joint states" if self.topic == JOINT_STATES else self.topic
        return (
            f"{what} recorded {self.recorded}, the bridge's own log {self.published}; "
            f"lost {self.lost} of the {self.spanned} stamped between the recording's first "
            "and last"
        )


def recording_loss(
    recorded: np.ndarray, published: np.ndarray, topic: str = JOINT_STATES
) -> RecordingLoss:
    """Compare stamps (any order) of the recording and of the bridge's log."""
    if len(recorded) == 0:
        return RecordingLoss(topic, 0, len(published), 0, 0)
    spanned = (published >= recorded.min()) & (published <= recorded.max())
    lost = spanned & ~np.isin(published, recorded)
    return RecordingLoss(
        topic,
        len(recorded),
        len(published),
        int(np.count_nonzero(spanned)),
        int(np.count_nonzero(lost)),
    )


def recordings(run_dir: Path) -> list[Path]:
    """The run's finished recordings: `recording`, then those of a respawned recorder
    (`recording_2`, ...: rig_common/ros/recorder_node.py fresh_output)."""
    found = [Path(run_dir) / "recording"]
    n = 2
    while (Path(run_dir) / f"recording_{n}").is_dir():
        found.append(Path(run_dir) / f"recording_{n}")
        n += 1
    return [bag for bag in found if (bag / "metadata.yaml").is_file()]


def run_recording_losses(run_dir: Path, bridge: str) -> list[RecordingLoss]:
    """For each topic of the bridge's log that the recordings have too (joint states first),
    in a run directory where both exist; else none. A respawned recorder's recordings count
    together: the time it was down is lost between the first's first stamp and the last's last."""
    from rig_common.bag.info import bag_info

    bags, log = recordings(run_dir), Path(run_dir) / bridge
    if not bags or not (log / "metadata.yaml").is_file():
        return []
    recorded_topics = {t["name"] for bag in bags for t in bag_info(bag)["topics"]}
    topics = sorted(
        (t["name"] for t in bag_info(log)["topics"] if t["name"] != PARAM_EVENTS),
        key=lambda name: (name != JOINT_STATES, name),
    )
    topics = [t for t in topics if t in recorded_topics]
    if not topics:
        return []
    parts = [topic_stamps(bag, topics) for bag in bags]
    recorded = {t: np.concatenate([p.get(t, np.zeros(0, np.int64)) for p in parts]) for t in topics}
    published = topic_stamps(log, topics)
    return [recording_loss(recorded[t], published[t], t) for t in topics]
