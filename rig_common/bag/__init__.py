"""Recording without a running ROS graph: rosbag2-format MCAP bags (Jazzy, metadata version 9).

- :mod:`.msgdefs`: schemas, type hashes and a rosbags typestore from the installed ``.msg`` files.
- :mod:`.writer`: :class:`BagWriter` (caller's thread).
- :mod:`.background_writer`: :class:`BackgroundBagWriter` (queue + daemon thread, for control
  loops).
- :mod:`.metadata`: the QoS text (:func:`qos_profiles_yaml`) and metadata.yaml;
  :mod:`.durable_file`: the fsync'd MCAP file.
- :mod:`.reader`: :func:`read_messages`, :func:`decode`, :func:`read_topic_arrays`.
- :mod:`.recover`: :func:`recover` an unfinished bag (writer killed, disk full).
- :mod:`.info`: :func:`bag_info` and :func:`format_info` (like ``ros2 bag info``).

None of these import rclpy.
"""

from .background_writer import BackgroundBagWriter, WriterStats
from .info import bag_info, format_info
from .metadata import qos_profiles_yaml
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
from .writer import BagWriteError, BagWriter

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
