"""Declare a node's ROS parameters from its component's config dataclass.

One dataclass per component is the single source of parameter names, types and defaults;
the node only asks for it, so YAML files and code cannot drift apart.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from rclpy.node import Node

ConfigT = TypeVar("ConfigT")


def declare_config(node: Node, config_type: type[ConfigT], prefix: str = "") -> ConfigT:
    """Declare every field of ``config_type`` as a parameter and build the config.

    Raises ValueError naming the parameter when a value has the wrong type or the
    dataclass rejects it.
    """
    values: dict[str, Any] = {}
    for field in dataclasses.fields(config_type):  # type: ignore[arg-type]
        default = field.default
        if default is dataclasses.MISSING:
            default = field.default_factory()  # type: ignore[misc]
        name = prefix + field.name
        value = node.declare_parameter(name, default).value
        if isinstance(default, float) and isinstance(value, int):
            value = float(value)
        if type(value) is not type(default):
            raise ValueError(
                f"parameter {name!r} must be {type(default).__name__}, got {value!r}"
            )
        values[field.name] = value
    return config_type(**values)
