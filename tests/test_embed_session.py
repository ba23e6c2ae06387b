"""NavSession: sync and async runs, cancellation from the host, events, belief save/restore."""

from __future__ import annotations

import asyncio
import json
import threading
from pathlib import Path
from typing import Any

import pytest

from haltnav_agent.agent.events import (
    EpisodeFinished,
    Event,
    HaltRaised,
    SnippetDispatched,
    SnippetEnded,
    StepTaken,
)
from haltnav_agent.embed import NavSession
from haltnav_agent.errors import BeliefFileError, UserError
from haltnav_agent.messages import ToolCall
from haltnav_agent.osmag.parse import load_map

BEDROOM_DOOR = "-200014"  # hallway <-> master_bedroom; the detour goes through the bathroom


def _session(obstacles: tuple[str, ...] = (), **kw: Any) -> NavSession:
    return NavSession.simulated("home_apartment", obstacles=obstacles, start="living_room", **kw)


def test_go_reaches_the_goal_and_keeps_the_pose() -> None:
    s = _session()
    ep = s.go("study")
    assert ep.success and ep.status == "succeeded"
    assert s.last_episode is ep and not s.running
    area = s.map.area_at(ep.final_pose.x, ep.final_pose.y, ep.final_pose.level)
    assert area is not None and area.label == "study"
    again = s.go("kitchen")  # starts where the last episode left the robot
    assert again.success and again.start_pose == ep.final_pose


def test_ago_runs_in_a_worker_thread() -> None:
    s = _session()
    threads: set[str] = set()
    s.subscribe(lambda ev: threads.add(threading.current_thread().name))
    ep = asyncio.run(s.ago("study"))
    assert ep.success
    assert threading.main_thread().name not in threads


def test_cancelling_the_awaiting_task_stops_the_episode() -> None:
    s = _session()
    started = threading.Event()
    s.on_progress(lambda ev: started.set() if isinstance(ev, SnippetDispatched) else None)

    async def host() -> None:
        task = asyncio.create_task(s.ago("master_bedroom"))
        while not started.is_set():
            await asyncio.sleep(0.005)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task

    asyncio.run(host())
    ep = s.last_episode
    assert ep is not None and ep.status == "cancelled" and not ep.success
    assert not s.running
    # The session is usable again, from where the robot stopped.
    assert s.go("master_bedroom").success


def test_cancel_from_another_thread_mid_snippet() -> None:
    s = _session()
    steps: list[int] = []

    def on_event(ev: Event) -> None:
        if isinstance(ev, StepTaken):
            steps.append(ev.step)
            if len(steps) == 5:
                threading.Thread(target=s.cancel).start()

    s.subscribe(on_event)
    ep = s.go("master_bedroom")
    assert ep.status == "cancelled"
    assert ep.steps < 40  # stopped within a few steps of the request, not at the goal


def test_each_run_and_call_has_its_own_cancel_event() -> None:
    s = _session()
    done = threading.Event()
    done.set()
    call = ToolCall(id="c1", name="get_route", arguments={"goal": "kitchen"})
    skipped = s.execute(call, cancel=done)  # cancelled while it waited: it does nothing
    assert skipped.is_error and (skipped.data or {})["status"] == "cancelled"
    assert not s.episode_open and s.last_episode is None
    mine = threading.Event()
    steps: list[int] = []

    def on_event(ev: Event) -> None:
        if isinstance(ev, StepTaken):
            steps.append(ev.step)
            if len(steps) == 5:
                done.set()  # someone else's event: no effect
                mine.set()

    s.subscribe(on_event)
    ep = s.go("master_bedroom", cancel=mine)
    assert ep.status == "cancelled" and ep.steps < 10
    assert s.go("master_bedroom").success  # the next run has a fresh event


def test_event_callbacks_fire_and_a_broken_one_is_harmless() -> None:
    s = _session(obstacles=(BEDROOM_DOOR,))
    progress: list[str] = []
    halts: list[HaltRaised] = []
    s.on_progress(lambda ev: progress.append(ev.kind))
    s.on_halt(halts.append)
    s.subscribe(lambda ev: 1 / 0)  # must not break the episode
    seen: list[Event] = []
    stop = s.subscribe(seen.append)
    ep = s.go("master_bedroom")
    assert ep.success and ep.halts >= 1
    assert len(halts) == ep.halts and halts[0].passage == BEDROOM_DOOR
    assert {"snippet_dispatched", "snippet_ended", "map_updated", "replanned"} <= set(progress)
    assert progress[-1] == "finished" and "step" not in progress and "halt" not in progress
    assert any(isinstance(e, StepTaken) for e in seen)
    stop()
    n = len(seen)
    s.go("kitchen")
    assert len(seen) == n


def test_a_second_go_while_one_runs_is_refused() -> None:
    s = _session()
    refused: list[str] = []

    def nested(ev: Event) -> None:
        if isinstance(ev, SnippetEnded) and not refused:
            try:
                threading_result = _run_in_thread(lambda: s.go("kitchen"))
            except UserError as exc:
                refused.append(exc.message)
            else:
                refused.append(f"ran: {threading_result}")

    s.subscribe(nested)
    assert s.go("study").success
    assert refused and "already running" in refused[0]


def _run_in_thread(fn: Any) -> Any:
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc

    t = threading.Thread(target=work)
    t.start()
    t.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def test_belief_round_trip_and_a_restored_closed_door_is_avoided(tmp_path: Path) -> None:
    first = _session(obstacles=(BEDROOM_DOOR,))
    ep = first.go("master_bedroom")
    assert ep.success and BEDROOM_DOOR in ep.invalidated
    path = first.save_belief(tmp_path / "belief.json")
    saved = json.loads(path.read_text())
    assert saved["format"] == "haltnav-belief" and BEDROOM_DOOR in saved["belief"]["closed"]

    # A fresh robot whose simulator has the door open: only the restored belief keeps it away.
    second = _session()
    assert BEDROOM_DOOR not in second.navigator.planner.belief.closed
    second.load_belief(path)
    assert second.belief == first.belief
    dispatched: list[str | None] = []
    second.on_progress(
        lambda ev: (
            dispatched.append(ev.target_passage) if isinstance(ev, SnippetDispatched) else None
        )
    )
    again = second.go("master_bedroom")
    assert again.success and again.halts == 0
    assert BEDROOM_DOOR not in dispatched and "-200016" in dispatched  # through the bathroom

    # Without the belief the same fresh robot takes the bedroom door.
    third = _session()
    direct: list[str | None] = []
    third.on_progress(
        lambda ev: direct.append(ev.target_passage) if isinstance(ev, SnippetDispatched) else None
    )
    assert third.go("master_bedroom").success and BEDROOM_DOOR in direct


def test_load_belief_rejects_bad_files(tmp_path: Path) -> None:
    s = _session()
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    with pytest.raises(UserError, match="cannot read belief file"):
        s.load_belief(junk)
    junk.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(UserError, match="not a haltnav belief file"):
        s.load_belief(junk)
    other = NavSession.simulated("office_floor")
    saved = other.save_belief(tmp_path / "office.json")
    with pytest.raises(UserError, match="saved on another map"):
        s.load_belief(saved)
    before = s.belief
    doc = json.loads(saved.read_text())
    doc["map_hash"] = s.map.content_hash
    doc["belief"]["closed"] = {"-999": {"reason": "x", "at": 0.0, "source": "belief"}}
    saved.write_text(json.dumps(doc))
    with pytest.raises(BeliefFileError, match="-999"):
        s.load_belief(saved)
    assert s.belief == before


def _saved(tmp_path: Path) -> tuple[NavSession, dict[str, Any]]:
    """A session whose belief has a closed door, and its saved document."""
    s = _session()
    s.navigator.planner.invalidate_passage(BEDROOM_DOOR, "a person in the doorway", at=100.0)
    return s, json.loads(s.save_belief(tmp_path / "good.json").read_text())


def _with_time(doc: dict[str, Any], at: str) -> bytes:
    """``doc`` as JSON with its first update time written as the raw token ``at``."""
    text = json.dumps(doc)
    assert text.count("100.0") == 2  # the closed door and its history event
    return text.replace("100.0", at, 1).encode()


HOSTILE: dict[str, Any] = {
    "not UTF-8": lambda doc: b"\xff\xfe" + json.dumps(doc).encode(),
    "nested past the parser": lambda doc: b"[" * 200_000 + b"]" * 200_000,
    "an integer past the float range": lambda doc: _with_time(doc, "1" + "0" * 400),
    "an integer past int()'s digits": lambda doc: _with_time(doc, "1" * 5000),
    "NaN": lambda doc: _with_time(doc, "NaN"),
    "Infinity": lambda doc: _with_time(doc, "Infinity"),
    "-Infinity": lambda doc: _with_time(doc, "-Infinity"),
    "1e999": lambda doc: _with_time(doc, "1e999"),
    "a string time": lambda doc: _with_time(doc, '"nan"'),
    "a boolean time": lambda doc: _with_time(doc, "true"),
    "a nested reason": lambda doc: (
        json.dumps(doc).replace('"a person in the doorway"', "[" * 900 + "]" * 900, 1).encode()
    ),
    "a list for a mapping": lambda doc: json.dumps(
        {**doc, "belief": {**doc["belief"], "closed": [1, 2]}}
    ).encode(),
    "a UTF-8 BOM": lambda doc: b"\xef\xbb\xbf" + json.dumps(doc).encode(),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_a_hostile_belief_file_is_one_error_and_keeps_the_belief(tmp_path: Path, case: str) -> None:
    s, doc = _saved(tmp_path)
    other = _session()
    other.navigator.planner.invalidate_passage("-200016", "kept", at=5.0)
    before = other.belief
    path = tmp_path / "hostile.json"
    path.write_bytes(HOSTILE[case](doc))
    with pytest.raises(BeliefFileError) as info:
        other.load_belief(path)
    assert info.value.path == str(path) and str(path) in info.value.message
    assert isinstance(info.value, UserError)
    assert other.belief == before
    other.load_belief(tmp_path / "good.json")  # the untouched file still loads
    assert other.belief == s.belief


def test_belief_paths_that_are_not_files(tmp_path: Path) -> None:
    import os
    import threading

    from haltnav_agent.embed.session import MAX_BELIEF_BYTES

    s = _session()
    before = s.belief
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    huge = tmp_path / "huge.json"
    with huge.open("wb") as fh:
        fh.truncate(MAX_BELIEF_BYTES + 1)
    cases = {
        tmp_path: "not a regular file",
        fifo: "not a regular file",  # opening it would wait for a writer forever
        tmp_path / "missing.json": "No such file",
        huge: "larger than 16 MiB",
    }
    for path, words in cases.items():
        box: dict[str, BaseException] = {}

        def load(p: Path = path, out: dict[str, BaseException] = box) -> None:
            try:
                s.load_belief(p)
            except BaseException as exc:  # noqa: BLE001 - carried to the test thread
                out["error"] = exc

        worker = threading.Thread(target=load, daemon=True)
        worker.start()
        worker.join(60)
        assert not worker.is_alive(), f"load_belief({path}) hangs"
        assert isinstance(box.get("error"), BeliefFileError), box
        assert words in str(box["error"])
    assert s.belief == before


def test_saved_belief_is_strict_json_and_a_failed_save_keeps_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import math
    import os

    from haltnav_agent.planning.belief import BeliefState, Blocked

    s, _ = _saved(tmp_path)
    path = tmp_path / "good.json"

    def strict(name: str) -> None:
        raise AssertionError(f"bare {name} in a saved belief")

    json.loads(path.read_text(), parse_constant=strict)
    with pytest.raises(UserError, match="finite"):
        s.navigator.planner.invalidate_passage("-200016", "when?", at=math.nan)
    assert "-200016" not in s.belief["closed"]
    # A NaN that got into a state some other way is refused on save, and nothing is written.
    s.navigator.planner.set_belief(BeliefState(closed={"-200016": Blocked("x", math.inf)}))
    with pytest.raises(BeliefFileError, match="cannot save"):
        s.save_belief(tmp_path / "nan.json")
    assert not (tmp_path / "nan.json").exists()
    s.navigator.planner.set_belief(BeliefState())
    old = path.read_bytes()

    def full_disk(src: object, dst: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    with pytest.raises(BeliefFileError, match="No space left on device"):
        s.save_belief(path)
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.json"]
    monkeypatch.undo()
    with pytest.raises(BeliefFileError, match="cannot save"):
        s.save_belief(path / "inside-a-file.json")


def test_write_map_marks_believed_closed_passages(tmp_path: Path) -> None:
    s = _session()
    s.navigator.planner.invalidate_passage(BEDROOM_DOOR, "a person in the doorway")
    out = s.write_map(tmp_path / "belief.osm")
    m = load_map(out)
    assert m.passages[BEDROOM_DOOR].closed
    assert not m.passages["-200016"].closed
    assert "a person in the doorway" in out.read_text()


def test_write_map_and_the_belief_file_hold_the_same_entries(tmp_path: Path) -> None:
    from haltnav_agent.planning.belief import BeliefState
    from haltnav_agent.planning.belief_tags import belief_from_map

    s = _session()
    pl = s.navigator.planner
    pl.block_pair("hallway", "-200009", "-200010", "a trolley", source="collision")
    pl.block_area("kitchen", "wet floor")
    pl.belief.see_object("keys", "-200002", 1.0, 4.5, 1, evidence="seen on the shelf")
    m = load_map(s.write_map(tmp_path / "all.osm"))
    saved = BeliefState.from_dict(
        json.loads(s.save_belief(tmp_path / "b.json").read_text())["belief"]
    )
    assert belief_from_map(m).entries() == saved.entries() == pl.belief.entries()
    assert len(saved.entries()) == 3


def test_sessions_share_a_belief_through_a_store(tmp_path: Path) -> None:
    store = f"sqlite:{tmp_path / 'fleet.db'}"
    a = _session(belief=store)
    a.navigator.planner.invalidate_passage("-200014", "depth: blocked", source="halt")
    b = _session(belief=store)  # another robot, later: it starts with A's halt
    ev = b.navigator.planner.belief.closed["-200014"]
    assert ev.source == "robot" and "depth: blocked" in ev.reason
    assert "-200014" not in b.navigator.planner.route("hallway", "master_bedroom").passages
    a.navigator.planner.restore_passage("-200014", "door open again", source="operator")
    # B learns of the reopening before its next query, without reloading anything.
    assert b.navigator.planner.route("hallway", "master_bedroom").passages == ("-200014",)


def test_tool_driven_episode_through_execute() -> None:
    s = _session()
    ids = iter(range(1, 100))
    ended: list[EpisodeFinished] = []
    s.subscribe(lambda ev: ended.append(ev) if isinstance(ev, EpisodeFinished) else None)

    def call(name: str, **args: Any) -> Any:
        return s.execute(ToolCall(id=f"c{next(ids)}", name=name, arguments=args))

    route = call("get_route", goal="study")  # opens an episode at the robot's pose
    assert not route.is_error and s.episode_open
    for _ in range(10):
        data = route.data or {}
        if data.get("next_passage"):
            out = call("dispatch_snippet", instruction="go on", target_passage=data["next_passage"])
        else:
            out = call("dispatch_snippet", instruction="to the goal", goal="goal")
            if (out.data or {}).get("at_goal"):
                break
        route = call("get_route", goal="study")
    bad = call("finish", succes=True)
    assert bad.is_error and "invalid arguments" in bad.content
    done = call("finish", success=True, message="there")
    assert not done.is_error and not s.episode_open
    ep = s.last_episode
    assert ep is not None and ep.success and ep.goal == "study"
    assert ep.llm_calls == len([m for m in ep.transcript if m.kind == "assistant"]) > 3
    assert [e.status for e in ended] == ["succeeded"]
    assert not s.execute(ToolCall(id="x", name="get_route", arguments={"goal": "kitchen"})).is_error
    with pytest.raises(UserError, match="tool-driven episode is open"):
        s.go("kitchen")
    closed = s.end_episode()
    assert closed is not None and closed.status == "cancelled" and not s.episode_open


def test_execute_without_a_placed_robot_is_an_error_result() -> None:
    s = NavSession.simulated("home_apartment")
    out = s.execute(ToolCall(id="c1", name="get_route", arguments={"goal": "study"}))
    assert out.is_error and "start_episode" in out.content
    started = s.start_episode("study", start="kitchen")
    assert started.status == "ok" and started.goal_area is not None
    # Words no place fits open the episode without a goal: the model grounds them or asks.
    moon = s.start_episode("the moon")
    assert moon.status == "no_goal" and moon.goal_area is None and s.episode_open
    assert "find_places" in moon.to_text()
    found = s.execute(ToolCall(id="c2", name="find_places", arguments={"query": "the moon"}))
    assert not found.is_error and found.data is not None and found.data["status"] == "unknown"


def test_progress_events_live_with_the_events_and_keep_their_old_import() -> None:
    from haltnav_agent.agent import events
    from haltnav_agent.embed import session

    assert session.PROGRESS_EVENTS is events.PROGRESS_EVENTS
    kinds = {cls.kind for cls in events.PROGRESS_EVENTS}
    assert kinds == {
        "snippet_dispatched", "snippet_ended", "replanned", "map_updated", "room_searched",
        "finished",
    }  # fmt: skip


def test_go_and_navigate_pass_via_and_honour_the_profile() -> None:
    s = NavSession.simulated("home_apartment", monitor="none", start="study")
    ep = s.go("kitchen", via=["bathroom"])
    entered = [e.to_area for e in ep.events if isinstance(e, SnippetDispatched)]
    assert ep.success and s.map.find_area("bathroom").id in entered
    out = s.execute(
        ToolCall(id="n1", name="navigate", arguments={"goal": "study", "avoid": ["the moon"]})
    )
    assert out.is_error and "the moon" in out.content
    s.profile = "wheelchair"
    assert s.profile.name == "wheelchair" and s.navigator.planner.profile is s.profile
    townhouse = NavSession.simulated(
        "home_townhouse", monitor="none", start="kitchen", profile="wheelchair"
    )
    ep = townhouse.go("bedroom_2")
    assert ep.status == "no_route" and "never takes stairs" in ep.message


def test_a_simulated_session_can_hide_the_objects_from_its_navigator() -> None:
    from haltnav_agent.embed.session import NavSession

    s = NavSession.simulated("home_studio_loft", hide_objects=True)
    assert s.navigator.map.objects == () and not s.navigator.map.object_index
    assert s.simulator is not None and s.simulator.world.objects
