"""``haltnav bench`` and ``haltnav bench-tasks`` when their output cannot be written."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from haltnav_agent.cli import cli

# One cheap episode: these tests are about where the results go.
ONE = ["bench", "--limit", "1", "--methods", "haltnav", "--levels", "L2", "--settings", "B",
       "--profile", "ideal",
       "--workers", "1"]  # fmt: skip


def _a_file(tmp_path: Path) -> Path:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    return blocker


def test_bench_into_a_path_through_a_file_exits_4_before_running(tmp_path) -> None:
    blocker = _a_file(tmp_path)
    out = CliRunner().invoke(cli, [*ONE, "--out", str(blocker / "bench")])
    assert out.exit_code == 4, out.output
    assert f"error: cannot write {blocker / 'bench'}: {blocker} is a file, not a folder" in (
        out.stderr
    )
    assert "Traceback" not in out.output


def test_a_report_that_cannot_be_written_is_printed_then_reported(tmp_path) -> None:
    (tmp_path / "report.md").mkdir()  # the report's place is taken by a folder
    out = CliRunner().invoke(cli, [*ONE, "--out", str(tmp_path)])
    assert out.exit_code == 4, out.output
    assert "Episode end status" in out.stdout and "| haltnav | B |" in out.stdout
    assert f"error: cannot write {tmp_path / 'report.md'}: it is a folder" in out.stderr
    records = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(records) == 1 and json.loads(records[0])["method"] == "haltnav"


# Writes past 2 KB fail with EFBIG (Python ignores SIGXFSZ): a disk that fills mid-run.
SMALL_FILES_ONLY = (
    "import resource, runpy, sys\n"
    "hard = resource.getrlimit(resource.RLIMIT_FSIZE)[1]\n"
    "resource.setrlimit(resource.RLIMIT_FSIZE, (2048, hard))\n"
    "sys.argv = ['haltnav', *sys.argv[1:]]\n"
    "runpy.run_module('haltnav_agent', run_name='__main__')\n"
)


def test_a_disk_that_fills_mid_run_exits_4_and_the_next_run_resumes(tmp_path) -> None:
    pytest.importorskip("resource")
    args = [*ONE, "--out", str(tmp_path)]
    full = subprocess.run(
        [sys.executable, "-c", SMALL_FILES_ONLY, *args], capture_output=True, text=True, timeout=600
    )
    assert full.returncode == 4, full.stderr
    log = tmp_path / "episodes.jsonl"
    assert f"error: cannot write {log}: File too large" in full.stderr
    assert "Traceback" not in full.stderr
    again = subprocess.run(
        [sys.executable, "-m", "haltnav_agent", *args], capture_output=True, text=True, timeout=600
    )
    assert again.returncode == 0, again.stderr
    assert f"note: skipped 1 line (1) of {log}" in again.stderr
    assert "resumed (already done): 0" in again.stdout and "ran now: 1" in again.stdout


def test_bench_tasks_into_a_path_through_a_file_exits_4(tmp_path) -> None:
    blocker = _a_file(tmp_path)
    target = blocker / "tasks.jsonl"
    out = CliRunner().invoke(
        cli, ["bench-tasks", "home_apartment", "--per-map", "2", "--out", str(target)]
    )
    assert out.exit_code == 4, out.output
    assert f"error: cannot write {target}: {blocker} is a file, not a folder" in out.stderr


def test_bench_tasks_on_a_map_without_rooms_exits_1_and_writes_nothing(tmp_path) -> None:
    from tests.osm_support import area_tags, box, node, osm, way

    nodes, ring = box("-a", 0, 0, 10, 2)
    text = osm(node("-1", 0, 0, "root='true'"), *nodes, way("-10", ring, area_tags("Hall", "1")))
    (tmp_path / "hall.osm").write_text(text)
    target = tmp_path / "tasks.jsonl"
    out = CliRunner().invoke(
        cli, ["bench-tasks", str(tmp_path / "hall.osm"), "--per-map", "2", "--out", str(target)]
    )
    assert out.exit_code == 1, out.output
    assert "0 of 2 tasks: the map has no room with a passage" in out.stderr
    assert "nothing written" in out.stderr and not target.exists()


def test_bench_tasks_then_bench_on_a_map_file_runs_from_anywhere(tmp_path, monkeypatch) -> None:
    from tests.bench_support import write_building

    write_building(tmp_path / "maps" / "b.osm")
    monkeypatch.chdir(tmp_path)
    made = CliRunner().invoke(
        cli, ["bench-tasks", "maps/b.osm", "--per-map", "1", "--out", "tasks/t.jsonl"]
    )
    assert made.exit_code == 0, made.output
    monkeypatch.chdir(tmp_path / "maps")
    out = CliRunner().invoke(
        cli, [*ONE, "--suite", str(tmp_path / "tasks" / "t.jsonl"), "--out", str(tmp_path / "o")]
    )
    assert out.exit_code == 0, out.output
    rec = json.loads((tmp_path / "o" / "episodes.jsonl").read_text().splitlines()[0])
    assert rec["status"] != "error", rec


def test_bench_where_every_episode_errors_exits_1(tmp_path) -> None:
    from haltnav_agent.bench.tasks import BenchTask, save_tasks
    from tests.bench_support import write_building

    path = write_building(tmp_path / "b.osm")
    # Starts inside the Office's column: every reset fails, so every episode is an error.
    task = BenchTask(
        task_id="t", map="b.osm", difficulty="easy", start=(2.0, 4.0, "1", 0.0),
        start_area="-11", goal_area="-12", goal_point=(6.0, 4.0, "1"),
        instructions={"L0": "Go to the Lab.", "L1": "Go to the Lab.", "L2": "Go to the Lab."},
    )  # fmt: skip
    suite = save_tasks([task], path.parent / "t.jsonl")
    out = CliRunner().invoke(cli, [*ONE, "--suite", str(suite), "--out", str(tmp_path / "o")])
    assert out.exit_code == 1, out.output
    assert "error: all 1 episodes ended in an error" in out.stderr
    assert "cannot reset at (2.00, 4.00)" in out.stderr


def test_a_bad_real_maps_folder_is_named_before_anything_runs(tmp_path) -> None:
    out = CliRunner().invoke(
        cli, [*ONE, "--real-maps", str(tmp_path / "absent"), "--out", str(tmp_path / "o")]
    )
    assert out.exit_code != 0 and "--real-maps" in out.output and "absent" in out.output
    assert not (tmp_path / "o").exists()
