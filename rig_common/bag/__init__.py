"""Recording without a running ROS graph: rosbag2-format MCAP bags (Jazzy, metadata version 9).

- :mod:`.msgdefs`: schemas, type hashes and a rosbags typestore from the installed ``.msg`` files.
- :mod:`.writer`: :class:`BagWriter` (caller's thread) and :class:`BackgroundBagWriter` (queue +
  daemon thread, for control loops).
- :mod:`.reader`: :func:`read_messages`, :func:`decode`, :func:`read_topic_arrays`.
- :mod:`.recover`: :func:`recover` an unfinished bag (writer killed, disk full).
- :mod:`.info`: :func:`bag_info` and :func:`format_info` (like ``ros2 bag info``).

None of these import rclpy.
"""

from .info import bag_info, format_info
from .msgdefs import (
    DefinitionNotFoundError,
    deserialize,
    message_class,
    new_message,
    schema_text,
    serialize,
    type_hash,
    typestore,
)
from .reader import BagReadError, decode, read_messages, read_topic_arrays
from .recover import RecoveryReport, recover, recover_bag
from .writer import BackgroundBagWriter, BagWriteError, BagWriter, WriterStats, qos_profiles_yaml

__all__ = [
    "BackgroundBagWriter",
    "BagReadError",
    "BagWriteError",
    "BagWriter",
    "DefinitionNotFoundError",
    "RecoveryReport",
    "WriterStats",
    "bag_info",
    "decode",
    "deserialize",
    "format_info",
    "message_class",
    "new_message",
    "qos_profiles_yaml",
    "read_messages",
    "read_topic_arrays",
    "recover",
    "recover_bag",
    "schema_text",
    "serialize",
    "type_hash",
    "typestore",
]
