"""One ROS 2 MCAP file per episode, readable by Foxglove, ``ros2 bag`` and ``rosbags``.

Message definitions come from the ``rosbags`` Humble type store (the text ``ros2 bag record``
embeds), messages are encoded as CDR by ``mcap_ros2``, and every log time and header stamp is the
episode's simulated time (Foxglove places a message by its ``header.stamp``). Frames: ``map`` (the
osmAG map's metres, levels stacked :data:`~haltnav_agent.record.tap.LEVEL_HEIGHT_M` apart),
``base_link`` (the pose the robot uses), ``camera_optical`` (z forward, x right, y down, at the
camera's height). When a backend's ``Observation.info`` carries ``true_pose`` or
``estimated_pose`` (``[x, y, level, yaw]``: noisy localisation), ``/tf`` also has
``map -> base_link_true`` or ``map -> base_link_estimate``.

The file is written under a temporary name and renamed when the episode ends, so an interrupted
episode never leaves a half file under the final name.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any, BinaryIO, Literal, get_args

import numpy as np

from haltnav_agent.camera import focal_px, principal_point
from haltnav_agent.errors import DependencyMissing
from haltnav_agent.executor.sim.images import depth_mm16
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.outputs import ensure_dir, output_error, output_errors
from haltnav_agent.record.tap import Channel, MapState, Scene, level_z, pose_from
from haltnav_agent.types import Observation, Pose

__all__ = ["TOPICS", "McapSink", "mcap_sinks"]

_NOTE_TOPICS: Mapping[Channel, str] = {c: f"/haltnav/{c}" for c in get_args(Channel)}
_TOPICS_BY_TYPE: Mapping[str, tuple[str, ...]] = {
    "sensor_msgs/msg/Image": ("/camera/color/image_raw", "/camera/depth/image_raw"),
    "sensor_msgs/msg/CameraInfo": ("/camera/color/camera_info",),
    "nav_msgs/msg/Odometry": ("/odom",),
    "tf2_msgs/msg/TFMessage": ("/tf", "/tf_static"),
    "nav_msgs/msg/Path": ("/plan", "/driven_path"),
    "visualization_msgs/msg/MarkerArray": ("/map_markers",),
    "std_msgs/msg/String": tuple(_NOTE_TOPICS.values()),
}
TOPICS: Mapping[str, str] = {
    topic: msgtype for msgtype, topics in _TOPICS_BY_TYPE.items() for topic in topics
}
"""Every topic of an episode recording and its ROS 2 message type."""
_PATH_TOPICS = {"planned": "/plan", "driven": "/driven_path"}

# Marker types and colours (RGBA).
_LINE_STRIP, _SPHERE, _TEXT = 4, 2, 9
_AREA = (0.55, 0.6, 0.65, 1.0)
_OPEN = (0.2, 0.75, 0.3, 1.0)
_CLOSED = (0.9, 0.1, 0.1, 1.0)
_GOAL = (1.0, 0.8, 0.0, 1.0)
# base_link (x forward, y left, z up) to the optical frame (z forward, x right, y down).
_OPTICAL = (-0.5, 0.5, -0.5, 0.5)


def _ros() -> tuple[Any, Any]:
    try:
        from mcap_ros2.writer import Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise DependencyMissing(
            exc.name or "mcap-ros2-support", "record", "Recording episodes as MCAP"
        ) from None
    return Writer, get_typestore(Stores.ROS2_HUMBLE)


@lru_cache(maxsize=1)
def _msgdefs() -> dict[str, str]:
    _, store = _ros()
    return {t: store.generate_msgdef(t, ros_version=2)[0] for t in set(TOPICS.values())}


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def _header(t_ns: int, frame: str) -> dict[str, Any]:
    return {"stamp": _stamp(t_ns), "frame_id": frame}


def _quat(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def _point(m: OsmAGMap, x: float, y: float, level: str | None) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": level_z(m, level)}


def _pose(m: OsmAGMap, p: Pose) -> dict[str, Any]:
    return {"position": _point(m, p.x, p.y, p.level), "orientation": _quat(p.yaw)}


def _transform(m: OsmAGMap, t_ns: int, child: str, p: Pose) -> dict[str, Any]:
    return {
        "header": _header(t_ns, "map"),
        "child_frame_id": child,
        "transform": {"translation": _point(m, p.x, p.y, p.level), "rotation": _quat(p.yaw)},
    }


def _colour(rgba: tuple[float, float, float, float]) -> dict[str, float]:
    return dict(zip("rgba", rgba, strict=True))


class McapSink:
    """Writes one episode to ``folder/<scene name>.mcap`` (see the module docstring).

    Args:
        folder: Where the file goes (made if missing).
        scene: The episode.

    Raises:
        DependencyMissing: ``mcap``, ``mcap-ros2-support`` or ``rosbags`` is not installed.
        OutputError: The folder or the file cannot be made.
    """

    def __init__(self, folder: str | Path, scene: Scene) -> None:
        writer_cls, _ = _ros()
        self.file = ensure_dir(folder) / f"{scene.name}.mcap"
        self._tmp = self.file.with_name(f".{self.file.name}.partial")
        self.map = scene.map
        with output_errors(self._tmp):
            self._fh: BinaryIO = self._tmp.open("wb")
        self._writer = writer_cls(self._fh)
        defs = _msgdefs()
        self._schemas = {t: self._writer.register_msgdef(t, defs[t]) for t in set(TOPICS.values())}
        self._seq: dict[str, int] = {}
        self._camera_h = 0.0
        self._drawn: MapState | None = None
        self._about = {"episode": scene.name, "map": scene.map.source or "", "goal": ""}

    def _write(self, topic: str, t_ns: int, message: Mapping[str, Any]) -> None:
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        try:
            self._writer.write_message(
                topic, self._schemas[TOPICS[topic]], message, log_time=t_ns, publish_time=t_ns,
                sequence=seq,
            )  # fmt: skip
        except OSError as exc:
            raise output_error(self.file, exc) from None

    # ---- the Sink protocol -----------------------------------------------------------------

    def begin(self, scene: Scene) -> None:
        """Write the camera mount on ``/tf_static``."""
        obs = scene.start
        self._camera_h = float(obs.info.get("camera_height_m", 0.88))
        mount = {
            "header": _header(scene.t_ns, "base_link"),
            "child_frame_id": "camera_optical",
            "transform": {
                "translation": {"x": 0.0, "y": 0.0, "z": self._camera_h},
                "rotation": dict(zip("xyzw", _OPTICAL, strict=True)),
            },
        }
        self._write("/tf_static", scene.t_ns, {"transforms": [mount]})

    def frame(self, t_ns: int, step: int, obs: Observation) -> None:
        """Images, camera info, odometry and transforms of one step."""
        del step
        m, pose = self.map, obs.pose
        tfs = [_transform(m, t_ns, "base_link", pose)]
        for key, child in (
            ("true_pose", "base_link_true"),
            ("estimated_pose", "base_link_estimate"),
        ):
            other = pose_from(obs.info.get(key))
            if other is not None:
                tfs.append(_transform(m, t_ns, child, other))
        self._write("/tf", t_ns, {"transforms": tfs})
        self._write(
            "/odom", t_ns,
            {
                "header": _header(t_ns, "map"), "child_frame_id": "base_link",
                "pose": {"pose": _pose(m, pose), "covariance": [0.0] * 36},
                "twist": {"covariance": [0.0] * 36},
            },
        )  # fmt: skip
        h, w = obs.rgb.shape[:2]
        f = focal_px(w, obs.hfov_deg)
        cx, cy = principal_point(w, h)
        self._write(
            "/camera/color/camera_info", t_ns,
            {
                "header": _header(t_ns, "camera_optical"), "height": h, "width": w,
                "distortion_model": "plumb_bob", "d": [0.0] * 5,
                "k": [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
                "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "p": [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            },
        )  # fmt: skip
        rgb = np.ascontiguousarray(obs.rgb, dtype=np.uint8)
        self._write("/camera/color/image_raw", t_ns, _image(t_ns, rgb, "rgb8"))
        depth = depth_mm16(obs.depth).astype("<u2")
        self._write("/camera/depth/image_raw", t_ns, _image(t_ns, depth, "16UC1"))

    def path(self, t_ns: int, kind: Literal["planned", "driven"], poses: Sequence[Pose]) -> None:
        """The planned route on ``/plan``, the driven path on ``/driven_path``."""
        m = self.map
        stamped = [{"header": _header(t_ns, "map"), "pose": _pose(m, p)} for p in poses]
        self._write(_PATH_TOPICS[kind], t_ns, {"header": _header(t_ns, "map"), "poses": stamped})

    def map_state(self, t_ns: int, state: MapState) -> None:
        """The map as markers: areas and passages per level, closed ones red, and the goal.

        When only the goal moved, only its markers are sent (viewers keep the others by their
        namespace and id).
        """
        last = self._drawn
        same = last is not None and (last.closed, last.blocked_areas) == (
            state.closed, state.blocked_areas,
        )  # fmt: skip
        markers = map_markers(self.map, t_ns, state)
        if same:
            markers = [mk for mk in markers if mk["ns"] == "goal"]
        self._drawn = state
        self._write("/map_markers", t_ns, {"markers": markers})

    def note(self, t_ns: int, channel: Channel, payload: Mapping[str, Any]) -> None:
        """One JSON ``std_msgs/String`` on the channel's topic."""
        if payload.get("kind") == "goal_set":
            self._about["goal"] = str(payload.get("instruction", ""))
        self._write(_NOTE_TOPICS[channel], t_ns, {"data": json.dumps(payload, default=str)})

    def end(self, t_ns: int) -> list[Path]:
        """Finish the file and move it to its name.

        Raises:
            OutputError: It cannot be finished or moved.
        """
        del t_ns
        with output_errors(self.file):
            # The metadata record goes last: the goal is known only once the dispatcher set it.
            self._writer.add_metadata("haltnav", self._about)
            self._writer.finish()
            self._fh.close()
            os.replace(self._tmp, self.file)
        return [self.file]


def _image(t_ns: int, pixels: np.ndarray[Any, Any], encoding: str) -> dict[str, Any]:
    h, w = pixels.shape[:2]
    channels = pixels.shape[2] if pixels.ndim == 3 else 1
    return {
        "header": _header(t_ns, "camera_optical"), "height": h, "width": w,
        "encoding": encoding, "is_bigendian": 0, "step": w * channels * pixels.itemsize,
        "data": np.ascontiguousarray(pixels).tobytes(),
    }  # fmt: skip


def map_markers(m: OsmAGMap, t_ns: int, state: MapState) -> list[dict[str, Any]]:
    """The osmAG map as ``visualization_msgs/Marker`` dicts, one namespace per level."""
    out: list[dict[str, Any]] = []

    def marker(ns: str, kind: int, pts: list[dict[str, float]], rgba: Any, **extra: Any) -> None:
        out.append({
            "header": _header(t_ns, "map"), "ns": ns, "id": len(out), "type": kind,
            "action": 0, "pose": {"orientation": {"w": 1.0}}, "points": pts,
            "color": _colour(rgba), "scale": {"x": 0.05, "y": 0.05, "z": 0.05},
            "frame_locked": True, **extra,
        })  # fmt: skip

    for area in m.areas.values():
        ring = [_point(m, x, y, area.level) for x, y in (*area.polygon, area.polygon[0])]
        blocked = area.id in state.blocked_areas
        marker(f"areas/{area.level}", _LINE_STRIP, ring, _CLOSED if blocked else _AREA)
    for p in m.passages.values():
        level = p.level if p.level is not None else m.areas[p.areas[0]].level
        ends = [_point(m, x, y, level) for x, y in p.segment]
        closed = p.id in state.closed or p.closed
        colour = _CLOSED if closed else _OPEN
        out_ns = f"passages/{level}"
        marker(out_ns, _LINE_STRIP, ends, colour, scale={"x": 0.15, "y": 0.15, "z": 0.15})
    if state.goal is not None:
        gx, gy, gl = state.goal
        marker("goal", _SPHERE, [], _GOAL, scale={"x": 0.6, "y": 0.6, "z": 0.6},
               pose={"position": _point(m, gx, gy, gl), "orientation": {"w": 1.0}})  # fmt: skip
        marker("goal", _TEXT, [], _GOAL, text=state.goal_label or "goal",
               scale={"x": 0.5, "y": 0.5, "z": 0.5},
               pose={"position": {**_point(m, gx, gy, gl), "z": level_z(m, gl) + 1.0},
                     "orientation": {"w": 1.0}})  # fmt: skip
    return out


def mcap_sinks(folder: str | Path) -> Any:
    """A sink factory for :class:`~haltnav_agent.record.tap.EpisodeTap`: one file per episode.

    The extra and the folder are checked at once, before any episode runs.

    Raises:
        DependencyMissing: The ``record`` extra is not installed.
        OutputError: The folder cannot be made.
    """
    _ros()
    ensure_dir(folder)
    return lambda scene: McapSink(folder, scene)
