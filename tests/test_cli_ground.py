"""``haltnav ground``: ranked candidates with evidence, the JSON shape, --from and --eval."""

from __future__ import annotations

import json

from click.testing import CliRunner

from haltnav_agent.cli import cli


def _run(*args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(cli, ["ground", *args])


def test_json_shape_with_a_start() -> None:
    res = _run("home_townhouse", "take me to the toilet", "--from", "bedroom_2", "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert set(doc) == {"status", "goal", "message", "candidates"}
    assert doc["status"] == "resolved"
    assert set(doc["goal"]) == {"area", "name", "object", "level"}
    assert doc["goal"]["name"] == "bathroom" and doc["goal"]["level"] == "2"
    assert doc["goal"]["object"] == "toilet"
    for c in doc["candidates"]:
        assert set(c) == {"area", "name", "level", "score", "cost_m", "why"}
        assert isinstance(c["cost_m"], float) and c["why"]
    assert [c["name"] for c in doc["candidates"]] == ["bathroom", "wc"]


def test_text_output_and_exit_codes() -> None:
    res = _run("office_floor", "where can I wash my hands")
    assert res.exit_code == 0, res.output
    assert res.stdout.startswith("resolved:") and "1. restroom (level 3)" in res.stdout
    amb = _run("office_floor", "the office")
    assert amb.exit_code == 1 and amb.stdout.startswith("ambiguous:")
    unk = _run("office_floor", "the swimming pool", "--json")
    assert unk.exit_code == 1 and json.loads(unk.stdout)["goal"] is None
    bad = _run("office_floor", "the toilet", "--from", "nowhere_room")
    assert bad.exit_code == 2 and "nowhere_room" in bad.stderr
    assert _run("office_floor").exit_code == 2  # TEXT missing


def test_a_user_prior_file(tmp_path) -> None:
    f = tmp_path / "p.toml"
    f.write_text('[[entry]]\ncues = ["defragment"]\nkinds = { server_room = 1.0 }\n')
    assert _run("office_floor", "defragment the disks").exit_code == 1
    res = _run("office_floor", "defragment the disks", "--prior", str(f), "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["goal"]["name"] == "server_room"


def test_eval_of_a_small_goal_set(tmp_path) -> None:
    gs = tmp_path / "goals.jsonl"
    gs.write_text(
        json.dumps({"map": "office_floor", "from": "lobby", "text": "I am hungry",
                    "category": "activity", "expect": ["kitchenette"]}) + "\n"
        + json.dumps({"map": "office_floor", "from": "lobby", "text": "the office",
                      "category": "name", "expect": ["office_301"]}) + "\n"
    )  # fmt: skip
    res = _run("--eval", str(gs), "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["requests"] == 2 and doc["accuracy"] == 0.5
    assert doc["by_category"] == {"name": 0.0, "activity": 1.0}
    assert doc["wrong"][0]["text"] == "the office" and doc["wrong"][0]["status"] == "ambiguous"
    table = _run("--eval", str(gs))
    assert "| activity | 1 | 1 | 100.0% |" in table.stdout
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"map": "office_floor"}\n')
    res = _run("--eval", str(bad))
    assert res.exit_code == 2 and "bad.jsonl:1" in res.stderr and "missing" in res.stderr
