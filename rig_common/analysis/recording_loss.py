"""Which joint states a run's recording lacks, counted against the bridge's own log (no ROS).

The graph's recorder is a DDS subscriber: starved of CPU, or with its socket full, it loses
messages. The bridge logs every joint state it publishes in process (sim_bridge/bridge_node.py,
`<run>/<bridge>/`), so the states missing from the recording are known exactly, by stamp. A
real-time recorder joins after the bridge has started publishing and stops with the graph, so
only the states stamped between the recording's first and last count as lost.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

JOINT_STATES = "/joint_states"


def joint_state_stamps(bag: Path) -> np.ndarray:
    """The stamps (ns, int64) of a bag's /joint_states, in the bag's order."""
    from rig_common.bag.reader import read_messages
    from rig_common.stamp_gaps import leading_stamp_ns

    return np.array(
        [leading_stamp_ns(d) for *_, d in read_messages(bag, [JOINT_STATES])], dtype=np.int64
    )


@dataclass(frozen=True)
class RecordingLoss:
    recorded: int  # joint states in the recording
    published: int  # joint states in the bridge's log
    spanned: int  # of those, stamped within the recording's first and last
    lost: int  # of those, not in the recording

    def describe(self) -> str:
        return (
            f"joint states recorded {self.recorded}, the bridge's own log {self.published}; "
            f"lost {self.lost} of the {self.spanned} stamped between the recording's first "
            "and last"
        )


def recording_loss(recorded: np.ndarray, published: np.ndarray) -> RecordingLoss:
    """Compare stamps (any order) of the recording and of the bridge's log."""
    if len(recorded) == 0:
        return RecordingLoss(0, len(published), 0, 0)
    spanned = (published >= recorded.min()) & (published <= recorded.max())
    lost = spanned & ~np.isin(published, recorded)
    return RecordingLoss(
        len(recorded), len(published), int(np.count_nonzero(spanned)), int(np.count_nonzero(lost))
    )


def run_recording_loss(run_dir: Path, bridge: str) -> RecordingLoss | None:
    """For a run directory whose recording and bridge log both exist, else None."""
    recording, log = Path(run_dir) / "recording", Path(run_dir) / bridge
    if not (recording / "metadata.yaml").is_file() or not (log / "metadata.yaml").is_file():
        return None
    return recording_loss(joint_state_stamps(recording), joint_state_stamps(log))
