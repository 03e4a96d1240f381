"""Message types a bag may hold: Jazzy's standard set plus ours, from their .msg text.

A bag's mcap schema carries a type's definition text (encoding ``ros2msg``, the
concatenated form ROS 2 tools write) and metadata.yaml its RIHS01 hash; both come from
rosbags' typestore, which also decodes messages when a bag is verified. rclpy needs the
generated Python class to subscribe and publish raw bytes. All three are looked up here.
Only ``pkg/msg/*`` types are recordable: the typestore cannot make definitions of action
parts (``*/action/*_FeedbackMessage``), so the recorder leaves action topics out.
"""

from __future__ import annotations

import importlib
import sys
from functools import cache
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from pgp_bag.errors import BagTypeError

PROJECT_PACKAGES = ("pgp_interfaces",)
_SOURCE_ROOT = Path(__file__).resolve().parent.parent / "ros_ws" / "src"


def _msg_folder(package: str) -> Path:
    """The installed msg folder of ``package``, else its source folder in ros_ws."""
    installed = Path(sys.prefix) / "share" / package / "msg"
    return installed if installed.is_dir() else _SOURCE_ROOT / package / "msg"


@cache
def project_typestore() -> Typestore:
    """The Jazzy typestore with every message of our packages registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in PROJECT_PACKAGES:
        for path in sorted(_msg_folder(package).glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    store.register(types)
    return store


def require_known(msgtype: str) -> None:
    """Raise BagTypeError unless ``msgtype`` is a ``pkg/msg/Name`` in the typestore."""
    if "/msg/" not in msgtype:
        raise BagTypeError(f"type {msgtype!r} is not a message type (pkg/msg/Name)")
    if msgtype not in project_typestore().fielddefs:
        raise BagTypeError(f"message type {msgtype!r} is unknown (not in Jazzy nor ours)")


def message_definition(msgtype: str) -> tuple[str, str]:
    """The ``ros2msg`` definition text of a known ``msgtype`` (with its dependencies, as
    ROS 2 tools store it in an mcap schema) and its RIHS01 type hash."""
    require_known(msgtype)
    store = project_typestore()
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


@cache
def starts_with_header(msgtype: str) -> bool:
    """True when a known ``msgtype``'s first field is a ``std_msgs/msg/Header``: its CDR
    bytes then begin with the header's stamp (after the 4-byte encapsulation)."""
    fields = project_typestore().fielddefs[msgtype][1]
    return bool(fields) and fields[0][0] == "header" and fields[0][1][1] == "std_msgs/msg/Header"


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``, e.g. ``sensor_msgs.msg.Image``."""
    package, _, name = msgtype.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError, ValueError):
        raise BagTypeError(f"message type {msgtype!r} has no Python class here") from None
