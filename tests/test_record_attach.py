"""``--record`` and ``--view`` as the commands attach them."""

from __future__ import annotations

import functools
import pickle
import sys
from pathlib import Path

import pytest

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.record.attach import Recording, ViewSpec, parse_view, record_episode


def test_view_values() -> None:
    assert parse_view("rerun") == ViewSpec("rerun")
    assert parse_view("rerun:out/ep.rrd") == ViewSpec("rerun", Path("out/ep.rrd"))
    with pytest.raises(UserError, match="give 'rerun'"):
        parse_view("foxglove")
    with pytest.raises(UserError, match="must end in .rrd"):
        parse_view("rerun:episode.mcap")


def test_nothing_asked_attaches_nothing() -> None:
    rec = Recording()
    assert not rec.active and rec(object()) is None  # type: ignore[arg-type]
    assert rec.close().status == "none"


@pytest.mark.parametrize(
    ("module", "kwargs", "extra"),
    [("mcap_ros2.writer", {"record_dir": "out"}, "record"),
     ("rerun", {"view": "rerun:ep.rrd"}, "view")],
)  # fmt: skip
def test_a_missing_extra_names_the_install_command(
    module: str, kwargs: dict[str, str], extra: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, module, None)  # makes the import fail
    with pytest.raises(DependencyMissing, match=rf"pip install 'haltnav-agent\[{extra}\]'"):
        Recording(**kwargs)


def test_the_bench_recorder_reaches_the_workers_and_names_files_by_key(tmp_path: Path) -> None:
    from haltnav_agent.bench.runner import EpisodeSettings, resume_key
    from haltnav_agent.record.tap import EpisodeTap

    observe = functools.partial(record_episode, str(tmp_path))
    settings = EpisodeSettings(observe=observe)
    back = pickle.loads(pickle.dumps(settings))
    assert back.observe is not None and back.observe.func is record_episode

    class Nav:
        def subscribe(self, fn: object) -> None:
            self.fn = fn

    tap = back.observe(Nav(), "haltnav/office_floor-000/L0/{O}")
    assert isinstance(tap, EpisodeTap)
    assert tap.name.format(n=1) == "haltnav_office_floor-000_L0_O"
    # A recorder changes no result, so it is no part of the resume key.
    from haltnav_agent.bench.generate import builtin_suite_path
    from haltnav_agent.bench.tasks import expand_episodes, load_tasks

    tasks = load_tasks(builtin_suite_path())[:1]
    spec = next(iter(expand_episodes(tasks, ("haltnav",), ("L0",), ("O",))))
    assert resume_key(spec, settings) == resume_key(spec, EpisodeSettings())
