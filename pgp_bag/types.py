"""Message types a bag may hold: Jazzy's standard set plus ours, from their .msg text.

rosbags needs a type's definition to write the bag's schema and to decode; rclpy needs
the generated Python class to subscribe and publish raw bytes. Both are looked up here.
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


def _interface_folder(package: str, kind: str) -> Path:
    """The installed ``msg``/``action`` folder of ``package``, else its source in ros_ws."""
    installed = Path(sys.prefix) / "share" / package / kind
    return installed if installed.is_dir() else _SOURCE_ROOT / package / kind


def _qualify(text: str, package: str, messages: set[str]) -> str:
    """Spell the package's own message types in full: rosbags would resolve a bare
    ``Detection`` inside an .action file to ``pkg/action/Detection``."""
    lines = []
    for line in text.splitlines():
        head, _, rest = line.partition(" ")
        if head.split("[")[0] in messages:
            line = f"{package}/msg/{head} {rest}"
        lines.append(line)
    return "\n".join(lines)


def _action_types(package: str, path: Path, messages: set[str]) -> dict[str, Any]:
    """The message types of an action that travel on topics (goal, result, feedback).

    ``<Name>_FeedbackMessage`` is what ``_action/feedback`` carries; its definition is
    fixed by rosidl (goal id + feedback), so its hash matches rclpy's.
    """
    name = f"{package}/action/{path.stem}"
    goal, result, feedback = _qualify(path.read_text(), package, messages).split("\n---")
    types: dict[str, Any] = {}
    for text, suffix in ((goal, "Goal"), (result, "Result"), (feedback, "Feedback")):
        types.update(get_types_from_msg(text, f"{name}_{suffix}"))
    wrapper = f"unique_identifier_msgs/UUID goal_id\n{name}_Feedback feedback\n"
    types.update(get_types_from_msg(wrapper, f"{name}_FeedbackMessage"))
    return types


@cache
def project_typestore() -> Typestore:
    """The Jazzy typestore with our packages' messages and action topic types registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in PROJECT_PACKAGES:
        msg_files = sorted(_interface_folder(package, "msg").glob("*.msg"))
        for path in msg_files:
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
        messages = {p.stem for p in msg_files}
        for path in sorted(_interface_folder(package, "action").glob("*.action")):
            types.update(_action_types(package, path, messages))
    store.register(types)
    return store


def require_known(msgtype: str) -> None:
    """Raise BagTypeError unless ``msgtype`` (``pkg/msg/Name``) is in the typestore."""
    if msgtype not in project_typestore().fielddefs:
        raise BagTypeError(f"message type {msgtype!r} is unknown (not in Jazzy nor ours)")


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``, e.g. ``sensor_msgs.msg.Image``."""
    package, kind, name = msgtype.split("/")
    try:
        module = importlib.import_module(f"{package}.{kind}")
        if kind == "action" and not hasattr(module, name):
            # Action parts live on the action class: Fetch_FeedbackMessage is Fetch.Impl's.
            action, _, part = name.partition("_")
            return getattr(getattr(module, action).Impl, part)
        return getattr(module, name)
    except (ImportError, AttributeError, ValueError):
        raise BagTypeError(f"message type {msgtype!r} has no Python class here") from None
