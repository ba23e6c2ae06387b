"""``haltnav sim render``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from haltnav_agent.cli import cli
from haltnav_agent.commands.sim import parse_pose, sim_group
from haltnav_agent.errors import UserError


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def test_render_writes_rgb_and_both_depth_pngs(runner: CliRunner, tmp_path: Path) -> None:
    out, dep, mm = tmp_path / "v.png", tmp_path / "d.png", tmp_path / "mm.png"
    res = runner.invoke(
        cli,
        [
            "sim",
            "render",
            "office_floor",
            "--pose",
            "13.5,7.3,3,-90",
            "-o",
            str(out),
            "--depth",
            str(dep),
            "--depth-mm",
            str(mm),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "level 3, in F3-COR-01" in res.output
    rgb = cv2.imread(str(out))
    assert rgb.shape == (240, 320, 3)
    assert cv2.imread(str(dep)).shape == (240, 320, 3)
    depth_mm = cv2.imread(str(mm), cv2.IMREAD_UNCHANGED)
    assert depth_mm.dtype == np.uint16 and depth_mm.shape == (240, 320)
    # Facing the south wall of the corridor through the open door of lab_robotics.
    assert depth_mm[120, 160] > 2000


def test_obstacle_closes_the_door_in_view(runner: CliRunner, tmp_path: Path) -> None:
    mm = tmp_path / "mm.png"
    res = runner.invoke(
        cli,
        [
            "sim",
            "render",
            "office_floor",
            "--pose",
            "13.5,7.3,-90",
            "--obstacle",
            "-200047",
            "-o",
            str(tmp_path / "v.png"),
            "--depth-mm",
            str(mm),
        ],
    )
    assert res.exit_code == 0, res.output
    centre = int(cv2.imread(str(mm), cv2.IMREAD_UNCHANGED)[120, 160])
    assert abs(centre - 1300) < 50


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--pose", "1,2"], "expected x,y,yaw or x,y,level,yaw"),
        (["--pose", "a,2,0"], "must be numbers"),
        (["--pose", "1,7,9,0"], "level '9' is not in the map"),
        (["--pose", "1,7,0", "--obstacle", "nope"], "no passage with id 'nope'"),
        (["--pose", "1,7,0", "--renderer", "vulkan"], "unknown renderer"),
    ],
)
def test_bad_arguments_give_clear_errors(
    runner: CliRunner, tmp_path: Path, args: list[str], message: str
) -> None:
    res = runner.invoke(
        cli, ["sim", "render", "office_floor", *args, "-o", str(tmp_path / "v.png")]
    )
    assert res.exit_code == 1
    assert message in res.output
    assert not (tmp_path / "v.png").exists()


def test_unknown_map_and_non_png_output(runner: CliRunner, tmp_path: Path) -> None:
    res = runner.invoke(
        cli, ["sim", "render", "atlantis", "--pose", "0,0,0", "-o", str(tmp_path / "v.png")]
    )
    assert res.exit_code == 1 and "neither a file nor a bundled map" in res.output
    res = runner.invoke(
        cli, ["sim", "render", "office_floor", "--pose", "1,7,0", "-o", str(tmp_path / "v.jpg")]
    )
    assert res.exit_code == 1 and "PNG" in res.output


def test_parse_pose_and_group_is_shared() -> None:
    x, y, level, yaw = parse_pose(" 1.5, -2 ,2, 90 ")
    assert (x, y, level) == (1.5, -2.0, "2") and yaw == pytest.approx(1.5707963)
    with pytest.raises(UserError):
        parse_pose("1,2,inf")
    assert "render" in sim_group.commands
    assert cli.commands["sim"] is sim_group


def test_render_to_a_full_disk_exits_4_naming_the_file(runner: CliRunner, tmp_path: Path) -> None:
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    depth = tmp_path / "depth.png"
    depth.symlink_to("/dev/full")
    rgb = tmp_path / "new" / "v.png"  # a missing folder is made
    res = runner.invoke(
        cli,
        ["sim", "render", "office_floor", "--pose", "1,7,0", "-o", str(rgb), "--depth", str(depth)],
    )
    assert res.exit_code == 4, res.output
    assert f"error: cannot write {depth}: No space left on device" in res.output
    assert cv2.imread(str(rgb)) is not None and depth.is_symlink()
