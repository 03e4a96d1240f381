"""numpy <-> sensor_msgs/Image and CameraInfo (cv_bridge has no wheel for these machines)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CameraInfo, Image

# encoding -> (dtype, channels)
_ENCODINGS: dict[str, tuple[np.dtype, int]] = {
    "rgb8": (np.dtype(np.uint8), 3),
    "bgr8": (np.dtype(np.uint8), 3),
    "mono8": (np.dtype(np.uint8), 1),
    "32FC1": (np.dtype(np.float32), 1),
    "16UC1": (np.dtype(np.uint16), 1),
}


class ImageFormatError(ValueError):
    """An Image message whose encoding, size or step does not describe its data."""


def numpy_to_image(array: np.ndarray, encoding: str, stamp: Time, frame_id: str) -> Image:
    """Pack a HxW or HxWxC array into an Image with the given encoding."""
    dtype, channels = _ENCODINGS[encoding]
    data = np.ascontiguousarray(array, dtype=dtype)
    if data.ndim == 2:
        data = data[:, :, None]
    if data.ndim != 3 or data.shape[2] != channels:
        raise ImageFormatError(f"array of shape {array.shape} does not fit encoding {encoding}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(data.shape[0]), int(data.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = msg.width * channels * dtype.itemsize
    msg.data = data.tobytes()
    return msg


def image_to_numpy(msg: Image) -> np.ndarray:
    """Unpack an Image into HxW (one channel) or HxWxC, checking it is well formed."""
    if msg.encoding not in _ENCODINGS:
        known = sorted(_ENCODINGS)
        raise ImageFormatError(f"unsupported encoding {msg.encoding!r}; known: {known}")
    dtype, channels = _ENCODINGS[msg.encoding]
    row = msg.width * channels * dtype.itemsize
    if msg.height == 0 or msg.width == 0:
        raise ImageFormatError("empty image")
    if msg.step != row:
        raise ImageFormatError(f"step {msg.step} != width * pixel size {row}")
    if len(msg.data) != msg.height * row:
        raise ImageFormatError(f"data has {len(msg.data)} bytes, expected {msg.height * row}")
    order = ">" if msg.is_bigendian else "<"
    array = np.frombuffer(bytes(msg.data), dtype=dtype.newbyteorder(order))
    shape = (msg.height, msg.width) if channels == 1 else (msg.height, msg.width, channels)
    return array.reshape(shape).astype(dtype, copy=False)


def camera_info(
    width: int, height: int, fx: float, fy: float, cx: float, cy: float,
    stamp: Time, frame_id: str,
) -> CameraInfo:
    """A distortion-free pinhole CameraInfo."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.width, msg.height = width, height
    msg.distortion_model = "plumb_bob"
    msg.d = [0.0] * 5
    msg.k = [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg
