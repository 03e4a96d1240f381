"""pgp_perception node: RGB-D frames in, DetectionArray (world-frame pose samples) and an
overlay image out.

Subscribes /camera/color/image_raw (rgb8), /camera/depth/image_raw (32FC1) and
/camera/camera_info; a colour and a depth image with the same stamp make a frame. One
worker thread runs the core on the newest complete frame (frames that arrive while it
works are dropped, never queued). Publishes /perception/detections and
/perception/overlay; a rejected frame is logged and its reason published on
/perception/errors, and the node keeps serving. A frame that shows the same view as the
last one perceived is answered with its detections (restamped) without a new run. The
camera's extrinsic is a parameter (no tf2 here), by default the fixed pose pgp_world
gives its camera.

A managed (lifecycle) node: configure loads the models, activate subscribes and starts
the worker, deactivate stops both, cleanup drops the models. With autostart (the
default) it configures and activates itself at start-up and exits if the models do not
load; the launcher sets autostart false and drives the transitions, reporting a failed
configure with the reason /diagnostics carries (pgp_launch/lifecycle.py).
"""

from __future__ import annotations

import copy
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from pgp_interfaces.msg import DetectionArray
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header, String

from pgp_perception.frame_change import FrameChangeConfig, same_view
from pgp_perception.geometry import CameraModel
from pgp_perception.messages import FrameRejected, detection_array, frame_arrays, overlay
from pgp_perception.pipeline import Perception, PerceptionConfig
from pgp_ros.diagnostics import NodeDiagnostics
from pgp_ros.images import numpy_to_image
from pgp_ros.lifecycle import guard_change_state
from pgp_ros.params import declare_config
from pgp_ros.seeds import stamp_seed
from pgp_ros.spin import run_node
from pgp_world.camera import optical_pose
from pgp_world.config import CameraConfig
from pgp_world.records import CameraIntrinsics


@dataclass(frozen=True)
class PerceptionNodeConfig:
    """Parameters of the node besides the core's PerceptionConfig."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    """The camera's pose (the graph's shared camera); its optical frame is the images'."""
    world_frame: str = "world"
    seed: int = 0
    """With the image stamp, fixes a frame's MC-dropout masks and pose draws."""
    max_rate_hz: float = 0.0
    """Frames processed per second at most (0: as fast as they come). Perception takes a
    core while it runs; on a small machine a cap leaves the planner its share (the demo
    uses 1 Hz: the executor waits for the detections of a frame taken after its action)."""
    autostart: bool = True
    """Configure and activate at start-up; false: wait for the lifecycle transitions (the
    launcher's)."""
    reuse_unchanged_frames: bool = True
    """A frame that shows what the last perceived one showed (frame_change.same_view,
    parameters change.*) gets that frame's detections, restamped, instead of a new run:
    a robot standing still while it plans leaves the planner the core."""


@dataclass(frozen=True)
class _Perceived:
    """The last frame perceived and what was published for it."""

    rgb: np.ndarray
    depth: np.ndarray
    detections: DetectionArray
    overlay: Image


@dataclass(frozen=True)
class _Frame:
    """A checked colour/depth pair waiting for the worker."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    header: Header


def _restamped(msg, stamp):
    """A shallow copy of a stamped message with a new stamp (same frame_id)."""
    out = copy.copy(msg)
    out.header = Header(stamp=stamp, frame_id=msg.header.frame_id)
    return out


def _stamp_key(header: Header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class PerceptionNode(LifecycleNode):
    def __init__(self) -> None:
        super().__init__("pgp_perception")
        guard_change_state(self)
        self.core_config = declare_config(self, PerceptionConfig)
        self.config = declare_config(self, PerceptionNodeConfig)
        self.change_config = declare_config(self, FrameChangeConfig, prefix="change.")
        self._last: _Perceived | None = None
        self.perception: Perception | None = None
        c = self.config
        self._position, self._quaternion = optical_pose(c.camera)
        if not np.all(np.isfinite(self._quaternion)):
            raise ValueError("camera.eye, camera.target and camera.up give no optical frame")
        if not c.max_rate_hz >= 0.0:
            raise ValueError("max_rate_hz must be >= 0 (0: no cap)")
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._rgb: dict[int, Image] = {}
        self._depth: dict[int, Image] = {}
        self._info: CameraInfo | None = None
        self._frame: _Frame | None = None
        self._camera_subs: list = []
        self._worker: threading.Thread | None = None
        self.detections_pub = self.create_publisher(DetectionArray, "/perception/detections", 10)
        self.overlay_pub = self.create_publisher(Image, "/perception/overlay", 2)
        self.errors_pub = self.create_publisher(String, "/perception/errors", 10)
        self.diagnostics = NodeDiagnostics(self, "pgp_perception", timer=False,
                                           queue=lambda: int(self._frame is not None))
        if c.autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise RuntimeError(f"perception failed to configure: "
                                   f"{self.diagnostics.health().last_error}")
            self.trigger_activate()

    # ----- lifecycle -----
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the models; FAILURE, with the reason on /diagnostics, if they do not."""
        try:
            self.perception = Perception.load(self.core_config)
        except Exception as err:
            reason = f"the models failed to load: {type(err).__name__}: {err}"
            self.get_logger().error(reason)
            self.diagnostics.error(reason)
            self.diagnostics.publish()
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info("perception configured")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        qos = qos_profile_sensor_data
        self._camera_subs = [
            self.create_subscription(Image, "/camera/color/image_raw", self._on_rgb, qos),
            self.create_subscription(Image, "/camera/depth/image_raw", self._on_depth, qos),
            self.create_subscription(CameraInfo, "/camera/camera_info", self._on_info, qos)]
        self._stop.clear()
        self._worker = threading.Thread(target=self._work, daemon=True)
        self._worker.start()
        self.get_logger().info("perception ready")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Unsubscribe and stop the worker (after the frame it perceives)."""
        for sub in self._camera_subs:
            self.destroy_subscription(sub)
        self._camera_subs = []
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=5.0)
        self._worker = None
        with self._lock:
            self._frame = None
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.perception, self._last = None, None
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.on_deactivate(state)
        return self.on_cleanup(state)

    def _on_info(self, msg: CameraInfo) -> None:
        self._info = msg

    def _on_rgb(self, msg: Image) -> None:
        self._pair(msg, self._rgb, self._depth, rgb_first=True)

    def _on_depth(self, msg: Image) -> None:
        self._pair(msg, self._depth, self._rgb, rgb_first=False)

    def _pair(self, msg: Image, mine: dict, other: dict, rgb_first: bool) -> None:
        key = _stamp_key(msg.header)
        with self._lock:
            partner = other.pop(key, None)
            if partner is None:
                mine[key] = msg
                for old in sorted(mine)[:-4]:
                    del mine[old]
                return
            info = self._info
        if info is None:
            self._reject("no camera_info received yet")
            return
        rgb_msg, depth_msg = (msg, partner) if rgb_first else (partner, msg)
        # Checked here, not in the worker: a bad frame is answered even when a newer
        # frame replaces it before the worker is free.
        try:
            rgb, depth, intrinsics = frame_arrays(rgb_msg, depth_msg, info)
        except FrameRejected as err:
            self._reject(str(err))
            return
        with self._lock:
            self._frame = _Frame(rgb, depth, intrinsics, rgb_msg.header)
        self._wake.set()

    def _reject(self, reason: str) -> None:
        self.get_logger().warning(f"frame rejected: {reason}")
        self.diagnostics.error(reason)
        self.errors_pub.publish(String(data=reason))

    def _work(self) -> None:
        period = 1.0 / self.config.max_rate_hz if self.config.max_rate_hz > 0 else 0.0
        while not self._stop.is_set():
            self.diagnostics.publish_due()
            if not self._wake.wait(0.1):
                continue
            self._wake.clear()
            with self._lock:
                frame, self._frame = self._frame, None
            if frame is not None:
                started = time.monotonic()
                self._process(frame)
                self.diagnostics.done(time.monotonic() - started)
                # The newest frame that arrives meanwhile waits; older ones are dropped.
                self._stop.wait(max(0.0, period - (time.monotonic() - started)))

    def _process(self, frame: _Frame) -> None:
        last = self._last
        if (self.config.reuse_unchanged_frames and last is not None
                and same_view(frame.rgb, frame.depth, last.rgb, last.depth,
                              self.change_config)):
            self.detections_pub.publish(_restamped(last.detections, frame.header.stamp))
            self.overlay_pub.publish(_restamped(last.overlay, frame.header.stamp))
            return
        camera = CameraModel.from_pose(frame.intrinsics, self._position, self._quaternion)
        # Seeded per frame (node seed + stamp): the same frame gives the same detections
        # and pose samples however many frames came before. Dropout draws from torch's
        # global generator, which only this worker thread uses.
        torch_seed, numpy_seed = stamp_seed(self.config.seed, frame.header.stamp).spawn(2)
        torch.manual_seed(int(torch_seed.generate_state(1, np.uint64)[0]))
        objects = self.perception.perceive(frame.rgb, frame.depth, camera,
                                           np.random.default_rng(numpy_seed))
        header = Header(stamp=frame.header.stamp, frame_id=self.config.world_frame)
        detections = detection_array(objects, header)
        image = numpy_to_image(overlay(frame.rgb, objects), "rgb8", frame.header.stamp,
                               frame.header.frame_id)
        if self._stop.is_set():  # deactivated or stopping while it perceived
            return
        self.detections_pub.publish(detections)
        self.overlay_pub.publish(image)
        self._last = _Perceived(frame.rgb, frame.depth, detections, image)

    def destroy_node(self) -> None:
        """Stop the worker: it ends after the frame it perceives (which it no longer
        publishes); a slow frame is not waited for beyond 2 s (the thread is a daemon)."""
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=2.0)
        super().destroy_node()


def main() -> None:
    raise SystemExit(run_node(PerceptionNode, executor="events"))


if __name__ == "__main__":
    main()
