"""The built-in suite: bundled maps' tasks, and real buildings' tasks found in their folder."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from haltnav_agent.bench.suite import REAL_MAPS_ENV, load_suite, real_maps_dir
from haltnav_agent.errors import UserError

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason="needs ../shared/maps/real")


@pytest.fixture
def nowhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working folder with no real maps near it, and no environment variable."""
    monkeypatch.delenv(REAL_MAPS_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@needs_real
def test_the_builtin_suite_holds_both_real_buildings_with_their_maps_checked() -> None:
    s = load_suite("builtin", real_maps=REAL)
    assert s.status == "full" and s.real_maps == REAL.resolve()
    real = [t for t in s.tasks if Path(t.map).parent == REAL.resolve()]
    assert {Path(t.map).name for t in real} == {
        "shanghaitech_merge_2.fixid.osm",
        "shanghaitech_merge_v1.semantic.osm",
    }
    # The fixid map's two floors: one task rides between them.
    assert any(t.start[2] != t.goal_point[2] for t in real if "fixid" in t.map)
    bundled = load_suite("bundled")
    assert len(s.tasks) == len(bundled.tasks) + len(real)
    assert load_suite("real", real_maps=REAL).tasks == tuple(real)


@needs_real
def test_the_environment_names_the_folder(nowhere: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(REAL_MAPS_ENV, str(REAL))
    assert real_maps_dir() == REAL.resolve()


def test_without_the_folder_the_real_buildings_are_left_out_and_said(nowhere: Path) -> None:
    s = load_suite("builtin")
    assert s.status == "bundled_only" and s.real_maps is None
    assert any("--real-maps" in n and "shanghaitech_merge_2.fixid.osm" in n for n in s.notes)
    with pytest.raises(UserError, match="--suite real: no real-maps folder"):
        load_suite("real")


@needs_real
def test_a_folder_missing_a_map_names_the_file(tmp_path: Path, nowhere: Path) -> None:
    d = tmp_path / "maps"
    d.mkdir()
    shutil.copy(REAL / "shanghaitech_merge_2.fixid.osm", d)
    with pytest.raises(UserError, match=r"--real-maps .*shanghaitech_merge_v1\.semantic\.osm"):
        load_suite("builtin", real_maps=d)
    with pytest.raises(UserError, match="not a folder"):
        real_maps_dir(tmp_path / "absent")
