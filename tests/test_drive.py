"""The baseline drive (library and ``haltnav sim drive``) and ``haltnav serve-policy``."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import urllib.request

import pytest
from click.testing import CliRunner

from haltnav_agent.agent.compose import build_policy, drive_route
from haltnav_agent.cli import cli
from haltnav_agent.errors import UnknownPassage, UserError
from haltnav_agent.executor.drive import route_start_pose, trajectory_crosses
from haltnav_agent.executor.policies.builtin import BuiltinPolicy
from haltnav_agent.executor.policies.http_client import HttpPolicy
from haltnav_agent.executor.policies.http_server import PolicyServer
from haltnav_agent.osmag.model import OsmAGMap
from haltnav_agent.osmag.parse import load_map
from haltnav_agent.planning import Planner
from haltnav_agent.resources import bundled_map
from haltnav_agent.testing import GridWorldBackend, box_walls
from haltnav_agent.types import Pose


@pytest.fixture(scope="module")
def apartment() -> tuple[OsmAGMap, Planner]:
    m = load_map(bundled_map("home_apartment"))
    return m, Planner(m)


def test_drive_arrives_and_reports_every_snippet(apartment: tuple[OsmAGMap, Planner]) -> None:
    m, planner = apartment
    steps: list[int] = []
    r = drive_route(
        m, "kitchen", "study", planner=planner, on_step=lambda ev: steps.append(ev.step)
    )
    assert r.status == "arrived" and r.collisions == 0
    assert len(r.snippets) == len(r.route.passages) + 1
    assert all(s.status == "arrived" for s in r.snippets)
    assert r.steps == sum(s.steps for s in r.snippets) == len(steps)
    assert r.start_pose.level == "1" and r.final_pose == r.snippets[-1].final_pose
    for pid in r.route.passages:
        assert r.passed(pid, m)
    j = r.to_json()
    assert {"status", "steps", "collisions", "final_pose", "snippets", "route"} <= set(j)
    assert j["snippets"][0]["target_passage"] == r.route.passages[0]
    json.dumps(j)


def test_drive_with_a_closed_door_stops_there(apartment: tuple[OsmAGMap, Planner]) -> None:
    m, planner = apartment
    route = planner.route("kitchen", "study")
    pid = route.passages[1]
    r = drive_route(m, "kitchen", "study", [pid], planner=planner)
    assert r.status == "stopped"
    assert len(r.snippets) == 2 and r.snippets[0].status == "arrived"
    assert f"passage {pid}" in r.message
    assert not r.passed(pid, m)


def test_drive_rejects_unknown_obstacles_and_foreign_backends(
    apartment: tuple[OsmAGMap, Planner],
) -> None:
    m, planner = apartment
    with pytest.raises(UnknownPassage, match="nope"):
        drive_route(m, "kitchen", "study", ["nope"], planner=planner)
    pid = planner.route("kitchen", "study").passages[0]
    with pytest.raises(UserError, match="built-in simulator"):
        drive_route(m, "kitchen", "study", [pid], backend=GridWorldBackend(), planner=planner)


def test_start_pose_is_free_and_faces_the_first_door(apartment: tuple[OsmAGMap, Planner]) -> None:
    m, planner = apartment
    route = planner.route("hallway", "kitchen")
    pose = route_start_pose(m, route)
    area = m.areas[route.areas[0]]
    assert area.contains(pose.x, pose.y)
    mx, my = m.passage(route.passages[0]).midpoint
    assert abs(pose.yaw - math.atan2(my - pose.y, mx - pose.x)) < 1e-9


def test_trajectory_crosses() -> None:
    seg = ((1.0, -1.0), (1.0, 1.0))
    assert trajectory_crosses([Pose(0, 0), Pose(2, 0)], seg)
    assert not trajectory_crosses([Pose(0, 0), Pose(0.9, 0)], seg)
    assert not trajectory_crosses([Pose(0, 2), Pose(2, 2)], seg)


def test_build_policy() -> None:
    assert isinstance(build_policy("builtin"), BuiltinPolicy)
    assert isinstance(build_policy(None), BuiltinPolicy)
    assert isinstance(build_policy("http://127.0.0.1:1"), HttpPolicy)
    p = BuiltinPolicy()
    assert build_policy(p) is p
    with pytest.raises(UserError, match="unknown policy"):
        build_policy("smart")


def test_executor_drive_keeps_the_old_names_and_never_plans() -> None:
    import ast
    import inspect

    import haltnav_agent.agent.compose as compose
    import haltnav_agent.executor.drive as drive

    # Old imports still work; the executor module itself imports no planner.
    assert drive.drive_route is compose.drive_route and drive.DriveResult is compose.DriveResult
    assert drive.make_policy is compose.build_policy
    tree = ast.parse(inspect.getsource(drive))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not any(m and m.startswith("haltnav_agent.planning.planner") for m in imported)
    assert "snippets_from_route" not in inspect.getsource(drive)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        drive.nope  # noqa: B018


def test_drive_on_a_foreign_backend(apartment: tuple[OsmAGMap, Planner]) -> None:
    # Any Backend drives; here a grid world with one box around the start: nowhere to go.
    m, planner = apartment
    route = planner.route("kitchen", "study")
    start = route_start_pose(m, route)
    walls = box_walls(start.x - 0.6, start.y - 0.6, start.x + 0.6, start.y + 0.6)
    r = drive_route(
        m, start, "study", backend=GridWorldBackend(walls), planner=planner, max_steps=30
    )
    assert r.status in ("stopped", "budget_exhausted") and len(r.snippets) == 1
    assert r.start_pose == start


# ---- CLI --------------------------------------------------------------------------------------


def test_cli_sim_drive_json() -> None:
    res = CliRunner().invoke(
        cli, ["sim", "drive", "home_apartment", "--from", "kitchen", "--to", "study", "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["status"] == "arrived" and out["collisions"] == 0
    assert len(out["final_pose"]) == 4 and out["snippets"]


def test_cli_sim_drive_text_obstacle_and_errors(apartment: tuple[OsmAGMap, Planner]) -> None:
    _, planner = apartment
    pid = planner.route("kitchen", "study").passages[1]
    runner = CliRunner()
    res = runner.invoke(
        cli,
        ["sim", "drive", "home_apartment", "--from", "kitchen", "--to", "study", "--obstacle", pid],
    )
    assert res.exit_code == 1
    assert res.output.startswith("stopped:") and f"closed in the simulator: {pid}" in res.output
    for args, needle in [
        (["--to", "study", "--obstacle", "999"], "no passage with id '999'"),
        (["--to", "atlantis"], "atlantis"),
    ]:
        res = runner.invoke(cli, ["sim", "drive", "home_apartment", "--from", "kitchen", *args])
        assert res.exit_code == 2 and needle in res.output
    res = runner.invoke(cli, ["sim", "drive", "no_such_map", "--from", "a", "--to", "b"])
    assert res.exit_code == 2 and "no_such_map" in res.output


def test_cli_sim_drive_over_http() -> None:
    with PolicyServer() as server:
        res = CliRunner().invoke(
            cli,
            [
                "sim", "drive", "home_studio_loft", "--from", "kitchen_area", "--to", "bathroom",
                "--policy", server.url, "--json",
            ],
        )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["status"] == "arrived"


def test_cli_serve_policy_serves_until_interrupted() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", "from haltnav_agent.cli import main; main()", "serve-policy"]
        + ["--port", "0"],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert "serving the built-in policy on http://127.0.0.1:" in line
        url = line.split(" on ")[1].split("/eval_vln")[0]
        with urllib.request.urlopen(f"{url}/health", timeout=5) as resp:
            assert json.loads(resp.read())["policy"] == "builtin"
        proc.send_signal(signal.SIGINT)
        # Generous: on loaded cores the interpreter can take seconds to reach its handler.
        rc = proc.wait(timeout=60)
        assert rc == 0 and "stopped" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_serve_policy_rejects_bad_noise() -> None:
    res = CliRunner().invoke(cli, ["serve-policy", "--port", "0", "--wrong-turn-p", "2"])
    assert res.exit_code == 2 and "wrong_turn_p" in res.output


def test_cli_sim_drive_snippet_budget_options() -> None:
    runner = CliRunner()
    base = ["sim", "drive", "home_apartment", "--from", "kitchen", "--to", "study", "--json"]
    res = runner.invoke(cli, [*base, "--snippet-steps", "5"])
    assert res.exit_code == 1, res.output
    out = json.loads(res.output)
    assert out["status"] == "budget_exhausted" and "no arrival in 5 steps" in out["message"]
    res = runner.invoke(cli, [*base, "--snippet-factor", "1.5"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, [*base, "--snippet-steps", "5", "--snippet-factor", "1.5"])
    assert res.exit_code == 2 and "not both" in res.output
    res = runner.invoke(cli, [*base, "--snippet-factor", "0.5"])
    assert res.exit_code == 2


def test_drive_up_the_real_elevator_along_long_corridors() -> None:
    # Issue 13 items 1 and 2 on merge_2.fixid (floors joined by its elevators): the 45 m
    # corridor leg to the elevator ran out of its fixed 200 steps, and after the ride up the
    # policy turned round in the doorway and rode down again.
    from tests.sim_support import REAL_MAPS

    m = load_map(REAL_MAPS / "shanghaitech_merge_2.fixid.osm")
    r = drive_route(m, "E1d-F1-14", "E1d-F2-14")
    assert r.status == "arrived", r.summary(m)
    assert r.final_pose.level == "2" and r.collisions == 0
    assert max(s.snippet.max_steps for s in r.snippets) > 200


def test_cli_serve_policy_rejects_bad_limits() -> None:
    for flag, value, needle in [
        ("--max-connections", "0", "max_connections must be >= 1"),
        ("--request-timeout", "-1", "request_timeout_s must be a finite number > 0"),
        ("--max-image-pixels", "0", "max_image_pixels must be >= 1"),
        ("--max-target-m", "0", "max_target_m must be a finite number > 0"),
    ]:
        res = CliRunner().invoke(cli, ["serve-policy", "--port", "0", flag, value])
        assert res.exit_code == 2 and needle in res.output
