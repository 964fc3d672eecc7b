"""rosbag2 metadata of an MCAP bag (Jazzy, metadata version 9): the MCAP header's library string,
the offered-QoS text of a channel and the text of metadata.yaml.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import yaml

__all__ = [
    "CUSTOM_METADATA_RECORD",
    "DEFAULT_QOS_PROFILE",
    "LIBRARY",
    "qos_profiles_yaml",
]


def _library() -> str:
    from rig_common.core.version import software

    try:
        theirs = version("mcap")
    except PackageNotFoundError:
        theirs = "unknown"
    return f"{software()} rig_common.bag (mcap-python {theirs})"


#: The MCAP header's library string.
LIBRARY = _library()
#: Name of the MCAP metadata record that carries the custom metadata (written at open, so that it
#: survives a crash; metadata.yaml's ``custom_data`` holds the same on close).
CUSTOM_METADATA_RECORD = "custom_data"
ROS_DISTRO = "jazzy"
METADATA_VERSION = 9

# --- QoS ----------------------------------------------------------------------------------------

#: rmw's "infinite" duration (RMW_DURATION_INFINITE), as rosbag2 writes it.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: rmw enum values in order (rmw/types.h), spelled as rmw_qos_*_policy_to_str spells them.
_ENUMS: dict[str, tuple[str, ...]] = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": (
        "system_default",
        "automatic",
        "manual_by_node",
        "manual_by_topic",
        "unknown",
        "best_available",
    ),
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_QOS_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)

#: What a default rclpy/rclcpp publisher offers (reliable, volatile, keep_last 10).
DEFAULT_QOS_PROFILE: Mapping[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(_INFINITE),
    "lifespan": dict(_INFINITE),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(_INFINITE),
    "avoid_ros_namespace_conventions": False,
}


def _enum_value(key: str, value: Any) -> str:
    names = _ENUMS[key]
    if hasattr(value, "name") and not isinstance(value, str):  # rclpy policy enums
        value = value.name
    if isinstance(value, bool):
        raise ValueError(f"QoS {key}: {value!r} is not a policy")
    if isinstance(value, int):
        if not 0 <= value < len(names):
            raise ValueError(f"QoS {key}: no policy with rmw value {value}")
        return names[value]
    text = str(value).lower()
    if text not in names:
        raise ValueError(f"QoS {key}: {value!r} is not one of {names}")
    return text


def _duration_value(key: str, value: Any) -> dict[str, int]:
    if value is None:
        return dict(_INFINITE)
    if hasattr(value, "nanoseconds"):  # rclpy.duration.Duration
        ns = int(value.nanoseconds)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    if isinstance(value, Mapping) and set(value) == {"sec", "nsec"}:
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    raise ValueError(f"QoS {key}: expected {{sec, nsec}} or a Duration, got {value!r}")


def _normalize_profile(profile: Any) -> dict[str, Any]:
    """One QoS profile (dict or rclpy QoSProfile-like object) -> canonical dict, defaults filled."""
    if isinstance(profile, Mapping):
        if unknown := set(profile) - set(_QOS_KEYS):
            raise ValueError(f"unknown QoS key(s) {sorted(unknown)}; known: {_QOS_KEYS}")
        given = dict(profile)
    else:
        given = {k: getattr(profile, k) for k in _QOS_KEYS if hasattr(profile, k)}
    out = dict(DEFAULT_QOS_PROFILE)
    out.update(given)
    for key in _ENUMS:
        out[key] = _enum_value(key, out[key])
    for key in _DURATIONS:
        out[key] = _duration_value(key, out[key])
    out["depth"] = int(out["depth"])
    out["avoid_ros_namespace_conventions"] = bool(out["avoid_ros_namespace_conventions"])
    return {k: out[k] for k in _QOS_KEYS}


def qos_profiles_yaml(profiles: Sequence[Any] | str | None = None) -> str:
    """The ``offered_qos_profiles`` text of rosbag2 version 9 (what yaml-cpp emits).

    Args:
        profiles: QoS profiles as dicts (keys as in :data:`DEFAULT_QOS_PROFILE`, policies as the
            strings ``keep_last``/``reliable``/... or rmw integers, durations as ``{sec, nsec}``),
            rclpy ``QoSProfile`` objects, or an existing YAML text; None: one default profile.

    Returns:
        A block-style YAML list, one ``- history: ...`` item per profile, no trailing newline,
        as yaml-cpp dumps it: the channel metadata holds this text, metadata.yaml (version 9)
        the same profiles as a YAML list.
    """
    if profiles is None:
        profiles = [DEFAULT_QOS_PROFILE]
    elif isinstance(profiles, str):
        profiles = yaml.safe_load(profiles) or []
        if not isinstance(profiles, list):
            raise ValueError("offered_qos_profiles YAML must be a list")
    items = [_normalize_profile(p) for p in profiles]
    if not items:
        return "[]"
    lines: list[str] = []
    for item in items:
        for index, key in enumerate(_QOS_KEYS):
            lead = "- " if index == 0 else "  "
            value = item[key]
            if key in _DURATIONS:
                lines += [f"{lead}{key}:", f"    sec: {value['sec']}", f"    nsec: {value['nsec']}"]
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines)


# --- metadata.yaml ------------------------------------------------------------------------------


class _MetadataDumper(yaml.SafeDumper):
    """SafeDumper that indents block sequences under their key, as rosbag2 (yaml-cpp) does."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def metadata_yaml(info: Mapping[str, Any], *, top_key: bool = True) -> str:
    """The text of metadata.yaml for ``info`` (the ``rosbag2_bagfile_information`` mapping).

    As rosbag2 does from version 9 on, each topic's ``offered_qos_profiles`` is written as a YAML
    list (parsed from the channel's QoS text, so both hold the same profiles; rosbag2 Jazzy
    refuses a string there, rosbags compares the parsed profiles).

    Args:
        info: the mapping (see :meth:`BagWriter.metadata`), QoS as the channel's text.
        top_key: nest it under ``rosbag2_bagfile_information`` (metadata.yaml) or not (the
            ``serialized_metadata`` of the MCAP ``rosbag2`` metadata record).
    """
    info = dict(info)
    info["topics_with_message_count"] = [
        {
            **t,
            "topic_metadata": {
                **t["topic_metadata"],
                "offered_qos_profiles": yaml.safe_load(t["topic_metadata"]["offered_qos_profiles"])
                or [],
            },
        }
        for t in info["topics_with_message_count"]
    ]
    return yaml.dump(
        {"rosbag2_bagfile_information": info} if top_key else info,
        Dumper=_MetadataDumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1000,
    )
