"""Episodes as ROS 2 MCAP, read back with ``rosbags`` (an independent reader of the format)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from record_support import RecordedRun
from sim_support import two_rooms

from haltnav_agent.camera import focal_px
from haltnav_agent.errors import OutputError
from haltnav_agent.executor.sim.images import depth_mm16
from haltnav_agent.record.mcap_writer import TOPICS, McapSink
from haltnav_agent.record.tap import MapState, Scene
from haltnav_agent.types import Observation, Pose

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402


def _messages(path: Path) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the file by topic: (log time, decoded message)."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        types = {c.topic: c.msgtype for c in reader.connections}
    out["__types__"] = [(0, types)]
    return out


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _frame(rng: np.random.Generator, pose: Pose, **info: Any) -> Observation:
    rgb = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
    depth = rng.uniform(0.2, 9.0, (6, 8)).astype(np.float32)
    depth[0, 0] = 0.0  # no reading
    return Observation(rgb, depth, pose, hfov_deg=70.0, info={"camera_height_m": 0.5, **info})


def test_frames_read_back_exactly_with_their_camera_and_poses(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    m = two_rooms()
    start = _frame(rng, Pose(1.0, 2.0, None, 0.0))
    moved = _frame(rng, Pose(1.25, 2.0, None, 0.3), true_pose=[1.3, 2.1, None, 0.25])
    sink = McapSink(tmp_path, Scene("ep", m, start, 5_000_000_000))
    sink.begin(Scene("ep", m, start, 5_000_000_000))
    sink.frame(5_000_000_000, 0, start)
    sink.frame(5_500_000_000, 1, moved)
    sink.map_state(5_500_000_000, MapState(closed={"P": "halted"}, goal=(6.0, 2.0, None)))
    sink.note(5_500_000_000, "halts", {"passage": "P", "score": 0.1})
    sink.note(5_500_000_000, "events", {"kind": "goal_set", "instruction": "the corridor"})
    assert sink.end(5_500_000_000) == [tmp_path / "ep.mcap"]
    assert not list(tmp_path.glob(".*partial"))

    got = _messages(tmp_path / "ep.mcap")
    types = got.pop("__types__")[0][1]
    for topic in ("/camera/color/image_raw", "/camera/depth/image_raw", "/tf", "/odom"):
        assert types[topic] == TOPICS[topic]
        # Log time and header stamp are both the simulated time.
        assert [t for t, _ in got[topic]] == [5_000_000_000, 5_500_000_000]
    for (_, msg), obs in zip(got["/camera/color/image_raw"], (start, moved), strict=True):
        assert msg.encoding == "rgb8" and msg.step == 8 * 3
        assert np.array_equal(np.asarray(msg.data).reshape(6, 8, 3), obs.rgb)
    for (t, msg), obs in zip(got["/camera/depth/image_raw"], (start, moved), strict=True):
        assert msg.encoding == "16UC1" and msg.step == 8 * 2 and _stamp(msg) == t
        mm = np.frombuffer(np.asarray(msg.data).tobytes(), "<u2").reshape(6, 8)
        assert np.array_equal(mm, depth_mm16(obs.depth)) and mm[0, 0] == 0
    info = got["/camera/color/camera_info"][0][1]
    f = focal_px(8, 70.0)
    assert (info.width, info.height) == (8, 6)
    assert np.allclose(info.k, [f, 0, 3.5, 0, f, 2.5, 0, 0, 1])
    frames = {tf.child_frame_id: tf for tf in got["/tf"][1][1].transforms}
    assert set(frames) == {"base_link", "base_link_true"}
    assert frames["base_link"].transform.translation.x == pytest.approx(1.25)
    assert frames["base_link_true"].transform.translation.x == pytest.approx(1.3)
    yaw = 2 * math.atan2(frames["base_link"].transform.rotation.z,
                         frames["base_link"].transform.rotation.w)  # fmt: skip
    assert yaw == pytest.approx(0.3)
    mount = got["/tf_static"][0][1].transforms[0]
    assert (mount.header.frame_id, mount.child_frame_id) == ("base_link", "camera_optical")
    assert mount.transform.translation.z == pytest.approx(0.5)
    markers = got["/map_markers"][0][1].markers
    door = next(mk for mk in markers if mk.ns.startswith("passages"))
    assert (door.color.r, door.color.g) == pytest.approx((0.9, 0.1))  # closed: red
    assert any(mk.ns == "goal" and mk.pose.position.x == pytest.approx(6.0) for mk in markers)
    assert json.loads(got["/haltnav/halts"][0][1].data) == {"passage": "P", "score": 0.1}
    from mcap.reader import make_reader

    with (tmp_path / "ep.mcap").open("rb") as f:
        about = [m.metadata for m in make_reader(f).iter_metadata()]
    assert about == [{"episode": "ep", "map": "", "goal": "the corridor"}]


def test_a_folder_that_is_a_file_is_refused_naming_it(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    scene = Scene("ep", two_rooms(), _frame(rng, Pose(1.0, 2.0)), 0)
    with pytest.raises(OutputError, match="out"):
        McapSink(blocker, scene)
    assert blocker.read_text() == "not a folder"


def _door_depth(run: RecordedRun, msgs: dict[str, list[tuple[int, Any]]]) -> tuple[float, float]:
    """Median depth where the closed door is in the halt frame, and the door's distance."""
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.resources import bundled_map

    halt_t, halt = msgs["/haltnav/halts"][0][0], json.loads(msgs["/haltnav/halts"][0][1].data)
    assert halt["passage"] == run.door
    depth = next(msg for t, msg in msgs["/camera/depth/image_raw"] if t == halt_t)
    info = next(msg for t, msg in msgs["/camera/color/camera_info"] if t == halt_t)
    tf = next(msg for t, msg in msgs["/tf"] if t == halt_t).transforms[0].transform
    x, y = tf.translation.x, tf.translation.y
    yaw = 2 * math.atan2(tf.rotation.z, tf.rotation.w)
    m = load_map(bundled_map("office_floor"))
    fx, cx, cy = info.k[0], info.k[2], info.k[5]
    cols, fwds = [], []
    for ex, ey in m.passage(run.door).segment:
        fwd = math.cos(yaw) * (ex - x) + math.sin(yaw) * (ey - y)
        left = -math.sin(yaw) * (ex - x) + math.cos(yaw) * (ey - y)
        cols.append(cx - fx * left / fwd)
        fwds.append(fwd)
    lo, hi = (int(max(min(cols), 0)), int(min(max(cols), depth.width - 1)))
    assert hi - lo >= 3, "the door is in view at the halt"
    mm = np.frombuffer(np.asarray(depth.data).tobytes(), "<u2").reshape(depth.height, depth.width)
    region = mm[int(cy) - 5 : int(cy) + 5, lo : hi + 1].astype(float) / 1000.0
    return float(np.median(region)), float(np.mean(fwds))


def test_the_issue_episode_records_every_topic_and_the_closed_door(
    recorded_run: RecordedRun,
) -> None:
    run = recorded_run
    msgs = _messages(run.mcap)
    types = msgs.pop("__types__")[0][1]
    assert types == dict(TOPICS)
    steps = run.summary["steps"]
    assert len(msgs["/camera/color/image_raw"]) == steps + 1  # the start and every step
    times = [t for t, _ in msgs["/camera/color/image_raw"]]
    assert times == sorted(set(times)) and times[1] - times[0] == 500_000_000
    for topic in ("/camera/color/image_raw", "/odom", "/plan"):
        assert all(_stamp(msg) == t for t, msg in msgs[topic])
    assert all(_stamp(mk) == t for t, msg in msgs["/map_markers"] for mk in msg.markers)
    # The halt is at the closed door, and its frame shows the door: near, where the door is.
    median, door_m = _door_depth(run, msgs)
    assert median == pytest.approx(door_m, abs=0.2) and median < 4.0
    belief = [json.loads(msg.data) for _, msg in msgs["/haltnav/belief"]]
    assert [b["target"] for b in belief] == run.summary["invalidated"]
    tools = [json.loads(msg.data)["name"] for _, msg in msgs["/haltnav/tool_calls"]]
    assert (
        "dispatch_snippet" in tools and tools.count("dispatch_snippet") == run.summary["snippets"]
    )
    # The last marker set draws the closed door red.
    last = next(
        msg.markers for _, msg in reversed(msgs["/map_markers"]) if len(msg.markers) > 2
    )  # fmt: skip
    red = {mk.id for mk in last if mk.ns.startswith("passages") and mk.color.r > 0.8}
    assert len(red) == 1
    driven = msgs["/driven_path"][-1][1].poses
    final = run.summary["final_pose"]
    assert (driven[-1].pose.position.x, driven[-1].pose.position.y) == pytest.approx(
        (final[0], final[1]), abs=1e-3
    )
    plans = [msg for _, msg in msgs["/plan"]]
    assert len(plans) >= 2  # the first route and the detour
