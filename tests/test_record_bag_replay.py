"""``haltnav replay``: bags written with ``rosbags`` from simulator frames, in every format."""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from sim_support import two_rooms

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.images import depth_mm16
from haltnav_agent.types import Observation, Pose

pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Bag1Writer  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Bag2Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

T0 = 1_700_000_000_000_000_000  # a real robot's clock: the epoch, not 0
DT = 200_000_000
BLOCKED = [(1.1, 2.3)]  # seconds since the bag's start: frames 6..11 (the door closed, near)


@pytest.fixture(scope="module")
def frames() -> list[Observation]:
    """A robot driving up to a door, closed and then open: 16 frames, 160x120."""
    from haltnav_agent.executor.sim.simulator import Simulator

    sim = Simulator(two_rooms(), width=160, height=120)
    out = []
    door = sim.close_passage("P")
    for x in np.linspace(0.8, 3.2, 8):
        out.append(sim.reset(Pose(float(x), 2.0, None, 0.0)))
    sim.remove_obstacle(door)
    for x in np.linspace(0.8, 3.2, 8):
        out.append(sim.reset(Pose(float(x), 2.0, None, 0.0)))
    return out


def write_bag(
    path: Path,
    kind: str,
    frames: Sequence[Observation],
    *,
    rgb_encoding: str = "rgb8",
    depth_encoding: str = "16UC1",
) -> Path:
    """A bag of colour, depth (2 ms after each colour frame) and camera info messages."""
    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = store.types
    if ros1:
        writer: Any = Bag1Writer(path)
    else:
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Bag2Writer(path, version=9, storage_plugin=plugin)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr

    def header(i: int, t: int) -> Any:
        stamp = types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
        extra = {"seq": i} if ros1 else {}
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id="camera", **extra)

    def image(i: int, t: int, px: np.ndarray[Any, Any], enc: str) -> bytes:
        h, w = px.shape[:2]
        msg = types["sensor_msgs/msg/Image"](
            header=header(i, t), height=h, width=w, encoding=enc, is_bigendian=0,
            step=px.strides[0], data=np.ascontiguousarray(px).view(np.uint8).reshape(-1),
        )  # fmt: skip
        return bytes(serialize(msg, "sensor_msgs/msg/Image"))

    f = 80.0 / np.tan(np.radians(79.0) / 2.0)
    roi = types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    with writer:
        rgb_c = writer.add_connection("/cam/color", "sensor_msgs/msg/Image", typestore=store)
        depth_c = writer.add_connection("/cam/depth", "sensor_msgs/msg/Image", typestore=store)
        info_c = writer.add_connection("/cam/info", "sensor_msgs/msg/CameraInfo", typestore=store)
        for i, obs in enumerate(frames):
            t = T0 + i * DT
            info = types["sensor_msgs/msg/CameraInfo"](
                header=header(i, t), height=120, width=160, distortion_model="plumb_bob",
                D=np.zeros(5), K=np.array([f, 0, 79.5, 0, f, 59.5, 0, 0, 1.0]), R=np.eye(3).ravel(),
                P=np.zeros(12), binning_x=0, binning_y=0, roi=roi,
            ) if ros1 else types["sensor_msgs/msg/CameraInfo"](
                header=header(i, t), height=120, width=160, distortion_model="plumb_bob",
                d=np.zeros(5), k=np.array([f, 0, 79.5, 0, f, 59.5, 0, 0, 1.0]), r=np.eye(3).ravel(),
                p=np.zeros(12), binning_x=0, binning_y=0, roi=roi,
            )  # fmt: skip
            writer.write(info_c, t, bytes(serialize(info, "sensor_msgs/msg/CameraInfo")))
            rgb = obs.rgb[:, :, ::-1] if rgb_encoding == "bgr8" else obs.rgb
            writer.write(rgb_c, t, image(i, t, rgb, rgb_encoding))
            depth = depth_mm16(obs.depth) if depth_encoding == "16UC1" else obs.depth
            writer.write(depth_c, t + 2_000_000, image(i, t, depth, depth_encoding))
    return path


def _direct(frames: Sequence[Observation], depth_m: bool = False) -> Any:
    """The scorer on the same frames (the bag's millimetre depth), evaluated directly."""
    from haltnav_agent.record.bag_replay import replay_label
    from haltnav_agent.rvh.evaluation import LabelledFrame, evaluate_scorer
    from haltnav_agent.rvh.scorers import make_scorer

    labelled = []
    for i, obs in enumerate(frames):
        t_s = i * DT / 1e9
        depth = obs.depth if depth_m else depth_mm16(obs.depth).astype(np.float32) / 1000.0
        blocked = any(a <= t_s <= b for a, b in BLOCKED)
        labelled.append(LabelledFrame(replay_label(str(i), blocked), obs.rgb, depth))
    return evaluate_scorer(make_scorer("depth"), labelled)


@pytest.mark.parametrize("kind", ["ros1", "mcap", "sqlite3"])
def test_replay_matches_the_direct_evaluation_in_every_bag_format(
    kind: str, frames: list[Observation], tmp_path: Path
) -> None:
    from haltnav_agent.record.bag_replay import replay_bag

    bag = write_bag(tmp_path / ("bag.bag" if kind == "ros1" else "bag"), kind, frames)
    result = replay_bag(
        bag, "/cam/color", depth_topic="/cam/depth", camera_info_topic="/cam/info",
        labels=BLOCKED, out=tmp_path / "out",
    )  # fmt: skip
    direct = _direct(frames)
    assert result.report is not None
    got, want = result.report, direct
    assert (got.tp, got.fp, got.fn, got.tn) == (want.tp, want.fp, want.fn, want.tn)
    assert (got.precision, got.recall) == (want.precision, want.recall)
    assert got.tp > 0 and want.n == len(frames) == len(result.frames)
    assert result.hfov_deg == pytest.approx(79.0)
    assert [f.t_s for f in result.frames] == pytest.approx([i * DT / 1e9 for i in range(16)])
    assert result.output.ok and not result.notes
    rows = (tmp_path / "out" / "scores.csv").read_text().splitlines()
    assert rows[0].startswith("index,t_s,score") and len(rows) == len(frames) + 1
    summary = json.loads((tmp_path / "out" / "report.json").read_text())
    assert summary["precision"] == want.precision and summary["recall"] == want.recall
    halts = sorted((tmp_path / "out" / "halts").glob("*.png"))
    assert len(halts) == len(result.halts) >= 1
    assert (tmp_path / "out" / "scores.png").stat().st_size > 0


def test_bgr_colour_metre_depth_and_every_nth_frame(
    frames: list[Observation], tmp_path: Path
) -> None:
    from haltnav_agent.record.bag_replay import read_frames

    bag = write_bag(tmp_path / "b.bag", "ros1", frames, rgb_encoding="bgr8", depth_encoding="32FC1")
    got = list(read_frames(bag, "/cam/color", depth_topic="/cam/depth", every=3))
    assert [f.index for f in got] == [0, 3, 6, 9, 12, 15]
    for f in got:
        assert np.array_equal(f.rgb, frames[f.index].rgb)
        assert f.depth is not None and np.array_equal(f.depth, frames[f.index].depth)


def test_a_depth_frame_too_far_from_the_colour_frame_is_not_paired(
    frames: list[Observation], tmp_path: Path
) -> None:
    from haltnav_agent.record.bag_replay import read_frames, replay_bag

    bag = write_bag(tmp_path / "b.bag", "ros1", frames[:3])
    assert all(f.depth is None for f in read_frames(bag, "/cam/color", depth_topic="/cam/depth",
                                                     sync_s=0.001))  # fmt: skip
    result = replay_bag(bag, "/cam/color", depth_topic="/cam/depth", sync_s=0.001)
    assert result.report is None and result.status == "scored"
    assert any("no depth frame" in n for n in result.notes)
    assert any("--camera-info" in n for n in result.notes)
    assert all(f.status == "unavailable" and not f.halt for f in result.frames)


def test_unknown_topics_and_bags_are_named_with_what_there_is(
    frames: list[Observation], tmp_path: Path
) -> None:
    from haltnav_agent.record.bag_replay import replay_bag

    bag = write_bag(tmp_path / "b.bag", "ros1", frames[:1])
    with pytest.raises(UserError, match=r"--depth topic '/depth' is not in .*/cam/color, /cam/d"):
        replay_bag(bag, "/cam/color", depth_topic="/depth")
    with pytest.raises(UserError, match="does not exist"):
        replay_bag(tmp_path / "missing.bag", "/cam/color")
    (tmp_path / "junk.bag").write_bytes(b"not a bag")
    with pytest.raises(UserError, match="cannot read bag .*junk.bag"):
        replay_bag(tmp_path / "junk.bag", "/cam/color")


def test_label_files_with_a_header_and_comments_and_bad_lines(tmp_path: Path) -> None:
    from haltnav_agent.record.bag_replay import load_labels

    good = tmp_path / "labels.csv"
    good.write_text("start_s,end_s\n1.0, 2.5  # the door\n\n# later\n4 6\n")
    assert load_labels(good) == ((1.0, 2.5), (4.0, 6.0))
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\nthree,4\n")
    with pytest.raises(UserError, match=r"bad.csv: line 2: 'three,4'"):
        load_labels(bad)
    backwards = tmp_path / "backwards.csv"
    backwards.write_text("5,4\n")
    with pytest.raises(UserError, match="line 1: the range 5.0..4.0 ends before it starts"):
        load_labels(backwards)
    with pytest.raises(UserError, match="--labels .*missing.csv: cannot read"):
        load_labels(tmp_path / "missing.csv")


def test_cli_replay_prints_precision_and_recall(frames: list[Observation], tmp_path: Path) -> None:
    from haltnav_agent.cli import cli

    bag = write_bag(tmp_path / "bag", "mcap", frames)
    labels = tmp_path / "labels.csv"
    labels.write_text("".join(f"{a},{b}\n" for a, b in BLOCKED))
    out = CliRunner().invoke(cli, [
        "replay", str(bag), "--rgb", "/cam/color", "--depth", "/cam/depth", "--camera-info",
        "/cam/info", "--labels", str(labels), "--out", str(tmp_path / "out"), "--json",
    ])  # fmt: skip
    assert out.exit_code == 0, out.output
    data = json.loads(out.stdout)
    want = _direct(frames)
    assert (data["precision"], data["recall"]) == (want.precision, want.recall)
    empty = CliRunner().invoke(cli, ["replay", str(bag), "--rgb", "/cam/info", "--out",
                                     str(tmp_path / "o2")])  # fmt: skip
    assert empty.exit_code == 2
    assert "--rgb topic '/cam/info' is a sensor_msgs/msg/CameraInfo topic" in empty.output
    shutil.rmtree(tmp_path / "out")
