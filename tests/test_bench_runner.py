from __future__ import annotations

import csv
import json
from dataclasses import replace

import pytest

from haltnav_agent.bench.generate import generate_tasks
from haltnav_agent.bench.report import CSV_COLUMNS, write_report
from haltnav_agent.bench.runner import (
    BenchConfig,
    EpisodeSettings,
    load_records,
    read_episode_log,
    resume_key,
    run_bench,
)
from haltnav_agent.bench.tasks import expand_episodes
from haltnav_agent.errors import OutputError, UserError
from haltnav_agent.planning.budget import StepBudget


@pytest.fixture(scope="module")
def tasks():
    ts = [t for t in generate_tasks("home_apartment", 6, seed=0) if t.obstacle][:2]
    assert len(ts) == 2
    return ts


CFG = BenchConfig(
    methods=("haltnav", "map_free_oracle"), levels=("L2",), workers=1, profile="ideal"
)


def test_run_scores_every_episode(tmp_path, tasks) -> None:
    run = run_bench(tasks, tmp_path, CFG)
    assert run.ran == 8 and run.skipped == 0 and len(run.records) == 8
    hn = [r for r in run.records if r["method"] == "haltnav"]
    assert all(r["sr"] == 1.0 and r["stop_called"] for r in hn if r["setting"] == "B")
    for r in run.records:
        assert 0.0 <= r["spl"] <= 1.0 and r["ne"] >= 0.0
        assert r["shortest_path_m"] > 0 and r["trajectory"]
    o = [r for r in hn if r["setting"] == "O"]
    assert all(r["obstacle"] for r in o)
    mf = [r for r in run.records if r["method"] == "map_free_oracle"]
    assert all(r["stop_called"] for r in mf if r["status"] in ("arrived", "stopped"))
    assert all(r["sr"] == float(r["ne"] < 3.0) for r in mf if r["stop_called"])


def test_resume_skips_done_and_redoes_torn_line(tmp_path, tasks) -> None:
    first = run_bench(tasks, tmp_path, CFG, limit=1)
    assert first.ran == 4
    path = tmp_path / "episodes.jsonl"
    with path.open("a") as f:
        f.write('{"key": "haltnav/' + tasks[1].task_id + '/L2/B", "sr": 1')  # killed mid-write
    second = run_bench(tasks, tmp_path, CFG)
    assert second.skipped == 4 and second.ran == 4 and second.bad_lines == (5,)
    keys = [r["key"] for r in load_records(tmp_path)]
    assert len(keys) == len(set(keys)) == 8


# One cheap episode per task: the resume tests are about the log, not the navigation.
ONE = BenchConfig(methods=("haltnav",), levels=("L2",), settings=("B",), workers=1, profile="ideal")


def test_resume_skips_lines_that_are_not_records_and_says_which(tmp_path, tasks) -> None:
    first = run_bench(tasks[:1], tmp_path, ONE)
    assert first.ran == 1 and first.bad_lines == ()
    log = tmp_path / "episodes.jsonl"
    with log.open("ab") as f:
        f.write(b"{}\n")  # valid JSON, not a record
        f.write(b'{"key": "caf\xe9"}\n')  # not UTF-8
        f.write(b"[1, 2]\n\n")  # not an object; a blank line is not counted as bad
        f.write(
            b'{"key": 7, "method": "m", "task_id": "t", "level": "L2", "setting": "B",'
            b' "status": "stopped", "sr": 1}\n'
        )  # a key that is not text
        f.write(b"[" * 100_000 + b"\n")  # nested past the recursion limit
    second = run_bench(tasks, tmp_path, ONE)
    assert second.bad_lines == (2, 3, 4, 6, 7)
    assert second.skipped == 1 and second.ran == 1 and len(second.records) == 2
    assert read_episode_log(tmp_path).status == "damaged"
    assert log.read_bytes().count(b"{}\n") == 1  # the log is appended to, never rewritten


def test_errored_episodes_are_retried_and_the_newest_record_counts(tmp_path, tasks) -> None:
    spec = next(expand_episodes(tasks[:1], ONE.methods, ONE.levels, ONE.settings))
    errored = {
        "key": spec.key, "method": spec.method, "task_id": spec.task.task_id,
        "map": spec.task.map, "difficulty": spec.task.difficulty, "level": spec.level,
        "setting": spec.setting, "status": "error", "error": "RuntimeError: the GPU fell over",
        "sr": 0.0, "spl": 0.0, "os": 0.0, "ne": None, "stop_called": False,
    }  # fmt: skip
    (tmp_path / "episodes.jsonl").write_text(json.dumps(errored) + "\n")
    run = run_bench(tasks[:1], tmp_path, ONE)
    assert run.ran == 1 and run.retried == 1 and run.skipped == 0
    assert [r["key"] for r in run.records] == [spec.key]
    assert run.records[0]["status"] != "error"
    again = run_bench(tasks[:1], tmp_path, ONE)
    assert again.ran == 0 and again.retried == 0 and again.skipped == 1
    assert [r["status"] for r in load_records(tmp_path)] == [run.records[0]["status"]]


def test_resume_runs_again_what_other_settings_recorded(tmp_path, tasks) -> None:
    first = run_bench(tasks[:1], tmp_path, ONE)
    assert first.ran == 1 and first.records[0]["resume_key"]
    # Another scorer: the old record is not this run's result (it used to be reused).
    other = replace(ONE, scorer="depth")
    second = run_bench(tasks[:1], tmp_path, other)
    assert second.ran == 1 and second.superseded == 1 and second.retried == 0
    assert second.records[0]["resume_key"] != first.records[0]["resume_key"]
    again = run_bench(tasks[:1], tmp_path, other)
    assert again.ran == 0 and again.skipped == 1 and again.superseded == 0


@pytest.mark.parametrize(
    "change",
    [
        {"llm": "openai"},
        {"llm_options": {"model": "m"}},
        {"max_steps": 100},
        {"snippet_budget": StepBudget(fixed=50)},
        {"scorer": "people"},
        {"scorer_options": {"threshold": 0.4}},
        {"hide_objects": True},
    ],
)
def test_resume_key_changes_with_every_option_that_changes_a_result(tasks, change) -> None:
    spec = next(expand_episodes(tasks[:1], ONE.methods, ONE.levels, ONE.settings))
    base = {"llm": "route", "llm_options": None, "max_steps": 3000, "snippet_budget": None,
            "scorer": None, "scorer_options": None}  # fmt: skip
    st = EpisodeSettings(**base)
    key = resume_key(spec, st)
    assert key == resume_key(spec, EpisodeSettings(**base))
    assert resume_key(spec, EpisodeSettings(**{**base, **change})) != key
    seeded = spec.model_copy(update={"seed": 1})
    assert resume_key(seeded, st) != key
    moved = spec.model_copy(update={"task": spec.task.model_copy(update={"route_cost_m": 99.0})})
    assert resume_key(moved, st) != key


def test_a_folder_in_place_of_the_log_is_a_clear_error(tmp_path, tasks) -> None:
    (tmp_path / "episodes.jsonl").mkdir()
    with pytest.raises(OutputError) as info:
        run_bench(tasks[:1], tmp_path, ONE)
    assert info.value.path == str(tmp_path / "episodes.jsonl")
    assert "it is a folder, not the episode log" in info.value.message
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        run_bench(tasks[:1], blocker / "out", ONE)


def test_process_pool_matches_inline(tmp_path, tasks) -> None:
    cfg = BenchConfig(methods=("haltnav",), levels=("L2",), settings=("B",), workers=2)
    pooled = run_bench(tasks, tmp_path / "p", cfg)
    inline = run_bench(tasks, tmp_path / "i", BenchConfig(**{**cfg.__dict__, "workers": 1}))
    strip = lambda rs: sorted(  # noqa: E731
        (r["key"], r["sr"], r["steps"], round(r["spl"], 6)) for r in rs
    )
    assert strip(pooled.records) == strip(inline.records)


def test_ray_engine_on_a_local_instance(tmp_path, tasks) -> None:
    pytest.importorskip("ray")
    cfg = BenchConfig(
        methods=("haltnav",),
        levels=("L2",),
        settings=("B",),
        workers=2,
        engine="ray",
        profile="ideal",
    )
    run = run_bench(tasks[:1], tmp_path, cfg)
    assert run.ran == 1 and run.records[0]["sr"] == 1.0


def test_report_files(tmp_path, tasks) -> None:
    run = run_bench(tasks, tmp_path, CFG)
    files = write_report(run.records, tmp_path / "rep", meta={"suite": "test"})
    rows = list(csv.DictReader(files.csv.open()))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert {r["method"] for r in rows} == {"haltnav", "map_free_oracle"}
    hn = next(r for r in rows if r["method"] == "haltnav")
    assert float(hn["sr_B"]) == 100.0
    assert float(hn["sr_drop"]) == pytest.approx(float(hn["sr_B"]) - float(hn["sr_O"]))
    md = files.markdown.read_text()
    assert "| haltnav | L2 |" in md and "SR Drop" in md
    # Object goals get their own table; the map-free method grounds and searches nothing.
    assert "| haltnav | B | mapped | 2 | 100.0 | 100.0 | 0.00 |" in md
    assert "| map_free_oracle |" not in md.split("Object goals")[1].split("\n\n")[1]
    assert len(json.loads(files.episodes_json.read_text())) == 8
    assert all(p.is_file() and p.stat().st_size > 1000 for p in files.plots)


def test_unknown_method_and_engine(tmp_path, tasks) -> None:
    with pytest.raises(UserError, match="unknown method"):
        run_bench(tasks, tmp_path, BenchConfig(methods=("nope",)))
    with pytest.raises(UserError, match="unknown engine"):
        run_bench(tasks, tmp_path, BenchConfig(engine="spark"))


def test_a_dispatcher_that_gives_up_near_the_goal_is_not_a_success(tmp_path) -> None:
    from haltnav_agent.agent.llm.scripted import ScriptedLLM
    from haltnav_agent.bench.methods import run_episode_spec
    from haltnav_agent.bench.tasks import BenchTask, EpisodeSpec
    from tests.bench_support import write_building

    # The robot starts 2 m from the goal point; the instruction names the Vault, which no
    # passage reaches, so the route tool says no route and the dispatcher gives up.
    path = write_building(tmp_path / "b.osm")
    task = BenchTask(
        task_id="t", map=str(path), difficulty="easy", start=(6.0, 3.0, "1", 0.0),
        start_area="-12", goal_area="-12", goal_point=(6.0, 5.0, "1"),
        instructions={"L0": "Go to the Vault.", "L1": "Go to the Vault.", "L2": "Go to the Vault."},
    )  # fmt: skip
    llm = ScriptedLLM(
        [("get_route", {"goal": "Vault"}), ("finish", {"success": False, "message": "no way"})]
    )
    spec = EpisodeSpec(task=task, level="L2", setting="B", method="haltnav")
    rec = run_episode_spec(spec, llm=llm)
    assert rec["status"] == "no_route" and rec["ne"] < 3.0
    assert rec["stop_called"] is False and rec["sr"] == 0.0 and rec["spl"] == 0.0
    assert rec["os"] == 1.0  # it was within the radius: OS needs no STOP


def test_object_goals_are_measured_to_the_object_mapped_or_searched_for(tasks) -> None:
    import math

    from haltnav_agent.bench.methods import run_episode_spec
    from haltnav_agent.bench.tasks import EpisodeSpec

    task = tasks[1]  # the desk in the study, where the robot starts: found in its first room
    assert task.goal_object is not None and task.goal_object_point is not None
    spec = EpisodeSpec(task=task, level="L2", setting="B", method="haltnav")
    mapped = run_episode_spec(spec, profile="ideal")
    hidden = run_episode_spec(spec, profile="ideal", hide_objects=True)
    ox, oy, _ = task.goal_object_point
    for rec in (mapped, hidden):
        assert rec["goal_object"] == task.goal_object and rec["sr"] == 1.0, rec
        x, y, _ = rec["trajectory"][-1]
        # NE is to the object (at least the straight line to it), not to the room's point.
        assert math.hypot(ox - x, oy - y) - 0.05 <= rec["ne"] < 3.0
    assert mapped["rooms_searched"] == 0 and mapped["search_steps"] == 0
    assert hidden["hide_objects"] and hidden["rooms_searched"] >= 1 and hidden["object_found"]
    assert hidden["detections"] >= 1 and hidden["search_steps"] > 0
    # A suite made before tasks carried the object's point: the object in the goal area.
    legacy = spec.model_copy(update={"task": task.model_copy(update={"goal_object_point": None})})
    old = run_episode_spec(legacy, profile="ideal")
    assert old["goal_object"] == task.goal_object and old["ne"] == pytest.approx(mapped["ne"])


def test_report_gives_grounding_accuracy_per_level() -> None:
    from haltnav_agent.bench.report import report_markdown, summarise

    def rec(task: str, level: str, setting: str, grounded: bool | None) -> dict[str, object]:
        return {"key": f"haltnav/{task}/{level}/{setting}", "method": "haltnav", "task_id": task,
                "level": level, "setting": setting, "status": "succeeded", "sr": 1.0,
                "spl": 1.0, "os": 1.0, "ne": 0.5, "grounded": grounded}  # fmt: skip

    recs = [rec(t, lv, st, lv == "L0" or t == "a") for t in "ab" for lv in ("L0", "L2p")
            for st in "BO"]  # fmt: skip
    rows = {r["level"]: r for r in summarise(recs)}
    assert rows["L0"]["grounding"] == 100.0 and rows["L2p"]["grounding"] == 50.0
    assert rows["L2p"]["sr_B"] == 100.0  # driven as well; understood half as often
    assert "| Grounding |" in report_markdown(recs)


def test_the_bench_takes_a_registered_detector_with_its_options(tasks) -> None:
    from haltnav_agent.bench.methods import run_episode_spec
    from haltnav_agent.bench.runner import EpisodeSettings, resume_key
    from haltnav_agent.bench.tasks import EpisodeSpec

    spec = EpisodeSpec(task=tasks[1], level="L2", setting="B", method="haltnav")
    # A detector that misses everything: the search goes on past the room holding the desk.
    blind = run_episode_spec(
        spec, profile="ideal", hide_objects=True, detector_options={"miss_rate": 1.0}
    )
    assert blind["hide_objects"] and not blind["object_found"] and blind["sr"] == 0.0
    assert blind["rooms_searched"] >= 2
    plain = EpisodeSettings(hide_objects=True)
    other = EpisodeSettings(hide_objects=True, detector_options={"miss_rate": 1.0})
    assert resume_key(spec, plain) != resume_key(spec, other)  # resume runs it again
