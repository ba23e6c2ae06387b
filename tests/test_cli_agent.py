"""``haltnav run``, ``tools``, ``demo`` and ``chat`` as people use them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from haltnav_agent.cli import cli

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.parametrize("fmt", ["openai", "anthropic", "mcp"])
def test_tools_match_golden_files(fmt: str) -> None:
    out = CliRunner().invoke(cli, ["tools", "--format", fmt])
    assert out.exit_code == 0, out.output
    golden = json.loads((GOLDEN / f"haltnav_tools_{fmt}.json").read_text())
    assert json.loads(out.output) == golden


def test_run_json_summary() -> None:
    out = CliRunner().invoke(
        cli, ["run", "home_apartment", "--goal", "fridge", "--from", "study", "--json"]
    )
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    for key in ("success", "status", "steps", "snippets", "halts", "replans", "invalidated",
                "llm_calls", "tokens", "path_length_m", "final_pose"):  # fmt: skip
        assert key in data
    assert data["success"] and data["status"] == "succeeded" and data["snippets"] >= 3


def test_run_json_finds_a_hidden_object_and_the_written_map_goes_straight_to_it(
    tmp_path,
) -> None:
    from haltnav_agent.osmag.parse import load_map

    written = tmp_path / "found.osm"
    args = ["run", "home_studio_loft", "--goal", "find the fridge", "--from", "bathroom", "--json"]
    out = CliRunner().invoke(cli, [*args, "--hide-objects", "--write-map", str(written)])
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert data["success"] and data["object_found"] and data["goal_object"] == "fridge"
    # The prior's kitchen first, though the robot stands in the bathroom: found there.
    assert data["rooms_searched"] == ["-200003"]
    assert data["distance_to_object_m"] <= 1.5 and len(data["object_position"]) == 3
    fridge = [o for o in load_map(written).objects if o.name == "fridge"]
    assert [o.area for o in fridge] == ["-200003"]
    again = json.loads(CliRunner().invoke(cli, ["run", str(written), *args[2:]]).output)
    assert again["success"] and again["object_found"] and again["rooms_searched"] == []
    place = json.loads(CliRunner().invoke(cli, [*args[:3], "kitchen_area", *args[4:]]).output)
    assert place["rooms_searched"] is None and place["object_found"] is None


def test_run_with_obstacle_detours_and_monitor_off_does_not(tmp_path) -> None:
    from haltnav_agent.agent.demo import choose_blocked_door
    from haltnav_agent.osmag.parse import load_map
    from haltnav_agent.planning.planner import Planner
    from haltnav_agent.resources import bundled_map

    m = load_map(bundled_map("office_floor"))
    pl = Planner(m)
    door = choose_blocked_door(m, pl, m.find_area("office_302").id, m.find_area("kitchenette").id)
    args = ["run", "office_floor", "--goal", "coffee machine", "--from", "office_302",
            "--obstacle", door, "--json"]  # fmt: skip
    out_map = tmp_path / "not" / "yet" / "belief.osm"  # missing folders are made
    full = json.loads(CliRunner().invoke(cli, [*args, "--write-map", str(out_map)]).output)
    assert full["success"] and door in full["invalidated"] and full["halts"] >= 1
    written = load_map(out_map)
    assert written.passage(door).closed
    assert "blocked" in written.passage(door).tags.get("haltnav:closed_reason", "")
    # The written map carries the whole entry: loading it restores the halt's evidence.
    restored = Planner(written).belief.closed[door]
    assert restored.source == "halt" and "blocked" in restored.reason and restored.expires
    none = CliRunner().invoke(cli, [*args, "--monitor", "none"])
    data = json.loads(none.output)
    assert data["halts"] == 0 and not data["invalidated"]


def _unwritable(kind: str, tmp_path: Path) -> tuple[Path, str]:
    """A path that cannot be written, and the reason the error must give."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    if kind == "under_a_file":
        return blocker / "belief.osm", f"{blocker} is a file, not a folder"
    if kind == "a_folder":
        return tmp_path, "it is a folder"
    if not Path("/dev/full").exists():
        pytest.skip("needs /dev/full")
    link = tmp_path / "full.osm"
    link.symlink_to("/dev/full")  # a disk that is always full
    return link, "No space left on device"


@pytest.mark.parametrize("kind", ["under_a_file", "a_folder", "full_disk"])
def test_run_prints_the_summary_then_the_write_error(kind: str, tmp_path) -> None:
    target, reason = _unwritable(kind, tmp_path)
    args = ["run", "home_apartment", "--goal", "fridge", "--from", "study", "--json"]
    out = CliRunner().invoke(cli, [*args, "--write-map", str(target)])
    assert out.exit_code == 4, out.output
    assert out.exception is None or isinstance(out.exception, SystemExit)
    assert json.loads(out.stdout)["status"] == "succeeded"
    assert f"error: cannot write {target}: {reason}" in out.stderr


def test_run_bad_input_names_it() -> None:
    out = CliRunner().invoke(
        cli, ["run", "home_apartment", "--goal", "kitchen", "--obstacle", "-1"]
    )
    assert out.exit_code == 2 and "-1" in out.output
    out = CliRunner().invoke(cli, ["run", "no_such_map", "--goal", "kitchen"])
    assert out.exit_code == 2 and "no_such_map" in out.output
    # Words no place fits still reach the dispatcher (from the first room), which asks back.
    out = CliRunner().invoke(cli, ["run", "home_apartment", "--goal", "swimming pool"])
    assert out.exit_code == 1 and "swimming pool" in out.output
    assert "[UNRESOLVED_GOAL] I could not find 'swimming pool'" in out.output
    args = ["run", "home_apartment", "--goal", "swimming pool", "--from", "study", "--json"]
    out = CliRunner().invoke(cli, args)
    assert out.exit_code == 1 and json.loads(out.output)["status"] == "unresolved_goal"


def test_demo_writes_picture_and_belief(tmp_path) -> None:
    out = CliRunner().invoke(cli, ["demo", "--out", str(tmp_path)])
    assert out.exit_code == 0, out.output
    text = out.output
    for expected in ("planned route", "HALT", "map updated", "new route", "SUCCESS"):
        assert expected in text
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    belief = (tmp_path / "belief.osm").read_text()
    assert (
        "osmAG:passage_status' v='closed'" in belief or 'osmAG:passage_status" v="closed"' in belief
    )


def test_demo_into_an_unwritable_folder_reports_after_the_episode(tmp_path) -> None:
    target, reason = _unwritable("under_a_file", tmp_path)
    out = CliRunner().invoke(cli, ["demo", "--out", str(target)])
    assert out.exit_code == 4, out.output
    assert "SUCCESS" in out.stdout and "wrote" not in out.stdout
    for name in ("demo.png", "belief.osm"):
        assert f"error: cannot write {target / name}: {reason}" in out.stderr


def test_chat_over_stdin_script() -> None:
    script = "\n".join([
        "where am I?",
        "which rooms are there",
        "what is in the kitchen?",
        "take me to the bedroom",  # two bedrooms: it asks back
        "2",
        "go to the fridge in the kitchen",
        "the swimming pool",
        "quit",
    ]) + "\n"  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "haltnav_agent", "chat", "home_apartment", "--from", "study"],
        input=script, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    out = proc.stdout
    assert proc.returncode == 0, proc.stderr
    assert "The robot is in study" in out
    assert "Places on this map:" in out and "kitchen" in out
    assert "In kitchen: fridge" in out
    assert "Which one do you mean?" in out and "1. kids_bedroom" in out
    assert "Arrived at master_bedroom" in out
    assert "Arrived at the fridge in kitchen" in out
    assert "I could not find 'the swimming pool' on this map" in out
    assert out.rstrip().endswith("Bye.")


def test_chat_answers_any_line_from_real_stdin() -> None:
    # A superscript two (a digit to str.isdigit(), not to int()), a number past int()'s 4300
    # digits and bytes that are not UTF-8, under a strict stdin decoder.
    lines = [
        b"take me to an office",  # nine offices, no word to choose by: the chat asks
        "\u00b2".encode(),
        b"9" * 5000,
        b"\xff\xfe",
        b"where am i",
    ]
    proc = subprocess.run(
        [sys.executable, "-m", "haltnav_agent", "chat", "office_floor"],
        input=b"\n".join([*lines, b"quit"]) + b"\n", capture_output=True, timeout=300,
        env={**os.environ, "PYTHONIOENCODING": "utf-8"},
    )  # fmt: skip
    out, err = proc.stdout.decode(), proc.stderr.decode()
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "Which one do you mean?" in out and "Pick a number from 1 to" in out
    assert out.count("you> robot> ") == len(lines) + 1  # every line answered, then Bye.
    assert out.rstrip().endswith("Bye.")


def test_run_rides_the_real_elevator_up_and_reaches_the_goal() -> None:
    # Issue 13 item 2: this run looped back down to level 1 after every ride up and ended
    # step_budget after 1364 steps. The collision monitor keeps the depth scorer's halts at
    # open doors (issue 13 item 4, still open) out of this test.
    from tests.sim_support import REAL_MAPS

    args = [
        "run", str(REAL_MAPS / "shanghaitech_merge_2.fixid.osm"), "--goal", "E1d-F2-14",
        "--from", "E1d-F1-14", "--monitor", "collision", "--json",
    ]  # fmt: skip
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert out["status"] == "succeeded" and out["final_pose"][2] == "2"


# ---- --llm openai against a loopback server --------------------------------------------------

OPENAI_RUN = ["run", "home_studio_loft", "--goal", "toilet", "--from", "bathroom"]
OPENAI_RUN += ["--llm", "openai"]


def test_run_openai_guided_with_the_served_model_and_limits(monkeypatch) -> None:
    from haltnav_agent.testing import FakeOpenAIServer

    monkeypatch.setenv("HALTNAV_LLM_MAX_TOKENS", "21")
    with FakeOpenAIServer(models=("/srv/smol",)) as srv:
        srv.reply(("find_places", {"query": "toilet"}))
        srv.reply(("set_goal", {"place": "toilet in bathroom"}))
        srv.reply(("get_route", {"goal": "goal"}))
        srv.reply(("dispatch_snippet", {"instruction": "Go to the toilet.", "goal": "goal"}))
        srv.reply(("finish", {"success": True}))
        out = CliRunner().invoke(cli, [*OPENAI_RUN, "--base-url", srv.base_url, "--json"])
        assert out.exit_code == 0, out.output
        assert json.loads(out.output)["status"] == "succeeded"
        chats = [r.body for r in srv.requests if r.method == "POST"]
    assert [r.method for r in srv.requests][0] == "GET"  # /v1/models: no --model given
    first = chats[0]
    assert first["model"] == "/srv/smol" and first["max_tokens"] == 21
    # A loopback server is guided: one tool a turn, the words and then the ids narrowed.
    assert [t["function"]["name"] for t in first["tools"]] == ["find_places"]
    assert first["tools"][0]["function"]["parameters"]["properties"]["query"]["enum"] == ["toilet"]
    assert first["tool_choice"] == "required"
    place = chats[1]["tools"][0]["function"]["parameters"]["properties"]["place"]
    assert [t["function"]["name"] for t in chats[1]["tools"]] == ["set_goal"]
    assert place["enum"][0] == "toilet in bathroom"
    route = chats[2]["tools"][0]["function"]["parameters"]["properties"]["goal"]
    assert route["enum"] == ["goal"]


def test_run_openai_unguided_without_enums() -> None:
    from haltnav_agent.testing import FakeOpenAIServer

    with FakeOpenAIServer() as srv:
        srv.reply(("finish", {"success": False}))
        args = [*OPENAI_RUN, "--base-url", srv.base_url, "--model", "m", "--guided", "off",
                "--max-tokens", "64", "--json"]  # fmt: skip
        out = CliRunner().invoke(cli, args)
        assert out.exit_code == 1 and json.loads(out.output)["status"] == "failed", out.output
        (req,) = srv.requests
    assert len(req.body["tools"]) == 12 and req.body["max_tokens"] == 64
    assert req.body["tool_choice"] == "auto" and "enum" not in json.dumps(req.body["tools"])


def test_run_openai_errors_are_clear() -> None:
    from haltnav_agent.testing import FakeOpenAIServer

    with FakeOpenAIServer(models=("a", "b")) as srv:
        out = CliRunner().invoke(cli, [*OPENAI_RUN, "--base-url", srv.base_url])
        assert out.exit_code == 2
        assert "serves 2: a, b; choose one (haltnav: --model)" in out.output
        srv.reply("late", delay_s=1.0)
        args = [*OPENAI_RUN, "--base-url", srv.base_url, "--model", "a", "--timeout", "0.2",
                "--json"]  # fmt: skip
        out = CliRunner().invoke(cli, args)
        assert out.exit_code == 1, out.output
        summary = json.loads(out.output)
        assert (
            summary["status"] == "llm_error" and "did not answer within 0.2 s" in summary["message"]
        )
    out = CliRunner().invoke(cli, [*OPENAI_RUN, "--timeout", "0"])
    assert out.exit_code == 2 and "--timeout" in out.output
    out = CliRunner().invoke(cli, [*OPENAI_RUN, "--max-tokens", "0"])
    assert out.exit_code == 2 and "--max-tokens" in out.output


def test_run_through_a_duplicated_corridor(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # Issue 13 item 3: the simulator put the robot in the copy of E1d-F2-COR-03 that has no
    # passages, and the episode ended no_route after 22 steps. The collision monitor keeps the
    # visual halting rule (issue 13 item 4) out of this test.
    monkeypatch.setenv("HALTNAV_CACHE", str(tmp_path / "cache"))
    real = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
    args = ["run", str(real / "shanghaitech_merge_v1.semantic.osm"), "--goal", "E1d-F2-05"]
    args += ["--from", "E1d-F2-12", "--monitor", "collision", "--json"]
    out = CliRunner().invoke(cli, args)
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert data["status"] == "succeeded" and data["goal_area"] == "-125333"


@pytest.mark.parametrize(
    "cmd", [["run", "home_apartment", "--goal", "study"], ["chat", "office_floor"]]
)
def test_run_and_chat_hand_the_shared_options_to_the_session(cmd: list[str]) -> None:
    # The scorer options reach the scorer's constructor, and a bad one is a clear usage error.
    out = CliRunner().invoke(cli, [*cmd, "--scorer", "depth", "--scorer-arg", "width=3"], input="")
    assert out.exit_code == 2
    assert "bad arguments for scorer 'depth'" in out.output and "'width'" in out.output
    out = CliRunner().invoke(cli, [*cmd, "--scorer-arg", "nokey"], input="")
    assert out.exit_code == 2 and "--scorer-arg 'nokey' must look like KEY=VALUE" in out.output
    out = CliRunner().invoke(cli, [*cmd, "--obstacle", "zz"], input="")
    assert out.exit_code == 2 and "no passage with id 'zz'" in out.output


def test_run_avoid_stairs_on_two_floors_says_why_not() -> None:
    args = ["run", "home_townhouse", "--goal", "bedroom_2", "--from", "kitchen", "--json"]
    out = CliRunner().invoke(cli, [*args, "--avoid", "stairs", "--monitor", "none"])
    assert out.exit_code == 3, out.output
    data = json.loads(out.output)
    assert data["status"] == "no_route" and data["snippets"] == 0
    assert "level 2 is reachable only through stairs ST-1" in data["message"]
    bad = CliRunner().invoke(cli, [*args, "--profile", "hovercraft"])
    assert bad.exit_code == 2 and "unknown robot profile" in bad.output


def test_run_record_and_view_are_checked_before_the_episode(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    args = ["run", "home_apartment", "--goal", "fridge", "--from", "study"]
    out = CliRunner().invoke(cli, [*args, "--record", str(blocker / "rec")])
    assert out.exit_code == 4 and f"cannot write {blocker / 'rec'}" in out.output
    assert "[SUCCESS]" not in out.output  # refused before the robot moved
    bad = CliRunner().invoke(cli, [*args, "--view", "foxglove"])
    assert bad.exit_code == 2 and "give 'rerun'" in bad.output


def test_chat_with_record_ends_cleanly_without_an_episode(tmp_path: Path) -> None:
    out = CliRunner().invoke(
        cli, ["chat", "home_apartment", "--record", str(tmp_path / "rec")], input="quit\n"
    )
    assert out.exit_code == 0, out.output
    assert (tmp_path / "rec").is_dir() and not list((tmp_path / "rec").iterdir())


def test_run_takes_a_registered_detector_with_its_options() -> None:
    base = ["run", "home_studio_loft", "--goal", "find the fridge", "--hide-objects"]
    # The options reach the detector's constructor, which names what is wrong.
    out = CliRunner().invoke(
        cli, [*base, "--detector", "openai", "--detector-arg", "model=vlm",
              "--detector-arg", "base_url=ftp://nowhere"],
    )  # fmt: skip
    assert out.exit_code == 2 and "OpenAIObjectDetector: base_url must be http(s)" in out.output
    out = CliRunner().invoke(cli, [*base, "--detector-arg", "seed"])
    assert out.exit_code == 2 and "--detector-arg" in out.output
    out = CliRunner().invoke(cli, [*base, "--detector", "nosuch"])
    assert out.exit_code == 2 and "sim" in out.output
