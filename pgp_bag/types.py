"""Message types a bag may hold: Jazzy's standard set plus ours, from their .msg text.

rosbags needs a type's definition to write the bag's schema and to decode; rclpy needs
the generated Python class to subscribe and publish raw bytes. Both are looked up here.
Only ``pkg/msg/*`` types are recordable: rosbags cannot write schemas of action parts
(``*/action/*_FeedbackMessage``), so the recorder leaves action topics out.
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


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``, e.g. ``sensor_msgs.msg.Image``."""
    package, _, name = msgtype.partition("/msg/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError, ValueError):
        raise BagTypeError(f"message type {msgtype!r} has no Python class here") from None
