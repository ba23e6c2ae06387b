"""A Rerun view of episodes: streamed to a viewer, or saved as an ``.rrd`` file.

One recording holds a session's episodes one after another on two timelines, ``sim_time``
(simulated seconds) and ``step`` (executor steps since the session began). Entities:
``world/map/<level>/areas`` and ``.../passages`` (closed passages red, re-logged when the belief
changes), ``world/goal``, ``world/robot`` (its pose) with ``world/robot/camera`` (a pinhole with
``rgb`` and ``depth`` images), ``world/route/planned`` and ``world/route/driven``, and text logs
``log/halts``, ``log/belief``, ``log/tool_calls`` and ``log/events``. Wall-clock times are left
out, so the same episode gives the same file. Needs ``rerun-sdk`` (extra ``view``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from haltnav_agent.camera import focal_px
from haltnav_agent.errors import DependencyMissing, OutputError
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.outputs import WriteOutcome, ensure_parent, output_errors
from haltnav_agent.record.tap import Channel, MapState, Scene, level_z
from haltnav_agent.types import Observation, Pose

__all__ = ["RerunSink", "RerunView"]

# Colours as Rerun takes them, 0xRRGGBBAA.
_AREA, _OPEN, _CLOSED = 0x8C96A5FF, 0x32BE50FF, 0xE61919FF
_GOAL, _PLANNED, _DRIVEN = 0xFFCD00FF, 0x3C82FFFF, 0xFF8C00FF
# Rerun's quaternions are xyzw; base_link (x forward, z up) to the camera's RDF optical frame.
_OPTICAL = (-0.5, 0.5, -0.5, 0.5)


def _rerun() -> Any:
    try:
        import rerun as rr
    except ImportError:
        raise DependencyMissing("rerun-sdk", "view", "The Rerun view") from None
    return rr


def _xyz(m: OsmAGMap, x: float, y: float, level: str | None) -> list[float]:
    return [float(x), float(y), level_z(m, level)]


class RerunView:
    """The Rerun recording of a session; its :meth:`sink` makes each episode's sink.

    Args:
        file: Save to this ``.rrd`` file; None spawns (or connects to) a Rerun viewer.

    Raises:
        DependencyMissing: ``rerun-sdk`` is not installed.
        OutputError: The file's folder cannot be made, or no viewer could be started.
    """

    def __init__(self, file: str | Path | None = None) -> None:
        rr = _rerun()
        self.rr = rr
        self.file = None if file is None else ensure_parent(file)
        self.stream = rr.RecordingStream("haltnav", recording_id="haltnav-session")
        # Wall-clock timelines would make every save of the same episode differ.
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)
        if self.file is None:
            try:
                self.stream.spawn()
            except Exception as exc:  # no viewer binary, no display ...
                raise OutputError(
                    "rerun viewer",
                    f"{type(exc).__name__}: {exc}",
                    hint="save it with --view rerun:FILE.rrd and open that with 'rerun FILE.rrd'",
                ) from None
        else:
            with output_errors(self.file):
                self.stream.save(str(self.file))
        self.steps = 0
        self.episodes = 0

    def sink(self, scene: Scene) -> RerunSink:
        """The sink of one episode (a :data:`~haltnav_agent.record.tap.SinkFactory`)."""
        self.episodes += 1
        return RerunSink(self, scene)

    def close(self) -> WriteOutcome:
        """Flush and close the stream; the ``.rrd`` written, if one was asked for."""
        with output_errors(self.file or "rerun viewer"):
            self.stream.flush()
            self.stream.disconnect()
        if self.file is None:
            return WriteOutcome("none")
        return WriteOutcome("written", (self.file,))


class RerunSink:
    """Logs one episode to a :class:`RerunView`'s stream (see the module docstring)."""

    def __init__(self, view: RerunView, scene: Scene) -> None:
        self.view = view
        self.rr = view.rr
        self.stream = view.stream
        self.map = scene.map

    def _at(self, t_ns: int) -> None:
        self.stream.set_time("sim_time", duration=t_ns / 1e9)
        self.stream.set_time("step", sequence=self.view.steps)

    def begin(self, scene: Scene) -> None:
        """The world's axes, the camera mount, and the episode's goal text."""
        rr, s = self.rr, self.stream
        s.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        height = float(scene.start.info.get("camera_height_m", 0.88))
        s.log(
            "world/robot/camera",
            rr.Transform3D(translation=[0.0, 0.0, height], quaternion=rr.Quaternion(xyzw=_OPTICAL)),
            static=True,
        )
        self._at(scene.t_ns)
        s.log("log/events", rr.TextLog(f"episode {scene.name}"))

    def frame(self, t_ns: int, step: int, obs: Observation) -> None:
        """The robot's pose and its camera images."""
        rr, s, m, p = self.rr, self.stream, self.map, obs.pose
        if step:
            self.view.steps += 1
        self._at(t_ns)
        yaw = rr.Quaternion(xyzw=[0.0, 0.0, float(np.sin(p.yaw / 2)), float(np.cos(p.yaw / 2))])
        s.log("world/robot", rr.Transform3D(translation=_xyz(m, p.x, p.y, p.level), quaternion=yaw))
        h, w = obs.rgb.shape[:2]
        s.log("world/robot/camera", rr.Pinhole(focal_length=focal_px(w, obs.hfov_deg), width=w,
                                               height=h))  # fmt: skip
        s.log("world/robot/camera/rgb", rr.Image(np.ascontiguousarray(obs.rgb, np.uint8)))
        s.log("world/robot/camera/depth", rr.DepthImage(obs.depth.astype(np.float32), meter=1.0))

    def path(self, t_ns: int, kind: Literal["planned", "driven"], poses: Sequence[Pose]) -> None:
        """The planned route or the driven path, as a 3-D line."""
        rr, m = self.rr, self.map
        self._at(t_ns)
        strip = [_xyz(m, p.x, p.y, p.level) for p in poses]
        colour = _PLANNED if kind == "planned" else _DRIVEN
        self.stream.log(f"world/route/{kind}", rr.LineStrips3D([strip], colors=[colour]))

    def map_state(self, t_ns: int, state: MapState) -> None:
        """Areas and passages per level (closed passages red) and the goal."""
        rr, s, m = self.rr, self.stream, self.map
        self._at(t_ns)
        for level in m.levels or (None,):
            areas = [a for a in m.areas.values() if a.level == level]
            rings = [[_xyz(m, x, y, a.level) for x, y in (*a.polygon, a.polygon[0])] for a in areas]
            colours = [_CLOSED if a.id in state.blocked_areas else _AREA for a in areas]
            s.log(f"world/map/{level}/areas", rr.LineStrips3D(rings, colors=colours))
            doors = [p for p in m.passages.values() if _passage_level(m, p.id) == level]
            segs = [[_xyz(m, x, y, level) for x, y in p.segment] for p in doors]
            shut = [_CLOSED if p.id in state.closed or p.closed else _OPEN for p in doors]
            s.log(f"world/map/{level}/passages",
                  rr.LineStrips3D(segs, colors=shut, radii=0.08))  # fmt: skip
        if state.goal is not None:
            gx, gy, gl = state.goal
            s.log("world/goal", rr.Points3D([_xyz(m, gx, gy, gl)], colors=[_GOAL], radii=0.3,
                                            labels=[state.goal_label or "goal"]))  # fmt: skip

    def note(self, t_ns: int, channel: Channel, payload: Mapping[str, Any]) -> None:
        """A text line on the channel's log."""
        rr = self.rr
        self._at(t_ns)
        level = rr.TextLogLevel.WARN if channel == "halts" else rr.TextLogLevel.INFO
        text = json.dumps(payload, default=str)
        self.stream.log(f"log/{channel}", rr.TextLog(text, level=level))

    def end(self, t_ns: int) -> list[Path]:
        """Flush what this episode logged (the stream stays open for the next)."""
        del t_ns
        with output_errors(self.view.file or "rerun viewer"):
            self.stream.flush()
        return []


def _passage_level(m: OsmAGMap, pid: str) -> str | None:
    p = m.passages[pid]
    return p.level if p.level is not None else m.areas[p.areas[0]].level
