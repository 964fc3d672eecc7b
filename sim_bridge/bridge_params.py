"""The parameters every simulator bridge shares (how a run starts and steps), declared once."""

from __future__ import annotations

from rig_common.core.parameters import Param


def graph_start_params() -> list[Param]:
    """When a run starts and how lockstep waits: for the WAM and the OCTARM bridges alike."""
    return [
        Param(
            "lockstep.step_timeout",
            float,
            1.0,
            "lockstep: longest wait for the command of one step before stepping without it",
            (1e-3, 60.0),
            unit="s",
        ),
        Param(
            "start.wait_for_subscribers",
            int,
            1,
            "start the run (lockstep: stepping; realtime: applying commands, the duration "
            "counted from then) once joint_states has this many subscribers, for 0.3 s",
            (0, 100),
            read_only=True,
        ),
        Param(
            "start.timeout",
            float,
            60.0,
            "give up if the subscribers have not appeared by then",
            (0.1, 3600.0),
            read_only=True,
            unit="s",
        ),
    ]


def publish_every_params(topics: tuple[str, ...]) -> list[Param]:
    """In-loop hosting (rig_common/ros/loop_host.py): how often each of the loop's topics goes out
    on DDS. `commands` covers the controllers' commands and outputs; their signal topics have their
    own state_rate. The recording and the logs get every message whatever these say."""
    return [
        Param(
            f"publish_every.{topic}",
            int,
            1,
            f"in-loop hosting: publish every n-th {topic} message on its topic (1: every one); "
            "the recording and the in-process logs keep every one",
            (1, 1_000_000),
            read_only=True,
        )
        for topic in (*topics, "commands")
    ]
