"""The Rerun view saved as ``.rrd`` and read back with Rerun's own reader."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from record_support import RecordedRun

from haltnav_agent.errors import OutputError

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402


def _columns(path: Path, wanted: dict[str, str]) -> dict[str, dict[int, Any]]:
    """``entity -> {step -> cell}`` of one column per entity, in one pass over the file."""
    out: dict[str, dict[int, Any]] = {e: {} for e in wanted}
    for chunk in RrdReader(path).stream().to_chunks():
        column = wanted.get(chunk.entity_path)
        if column is None:
            continue
        batch = chunk.to_record_batch()
        cells = batch.column(column)
        for i, step in enumerate(batch.column("step").cast("int64").to_pylist()):
            out[chunk.entity_path][step] = cells[i]
    return out


def test_the_rrd_reads_back_with_the_episodes_images_and_path(
    recorded_run: RecordedRun,
) -> None:
    from rosbags.highlevel import AnyReader

    run = recorded_run
    reader = RrdReader(run.rrd)
    assert [r.application_id for r in reader.recordings()] == ["haltnav"]
    paths = set(reader.store().schema().entity_paths())
    for entity in ("/world/robot", "/world/robot/camera/rgb", "/world/robot/camera/depth",
                   "/world/route/planned", "/world/route/driven", "/world/goal", "/log/halts",
                   "/log/belief", "/log/tool_calls"):  # fmt: skip
        assert entity in paths
    assert any(p.startswith("/world/map/") and p.endswith("/passages") for p in paths)

    cols = _columns(run.rrd, {
        "/world/robot/camera/rgb": "Image:buffer", "/world/route/driven": "LineStrips3D:strips",
        "/log/halts": "TextLog:text",
    })  # fmt: skip
    images = cols["/world/robot/camera/rgb"]
    steps = run.summary["steps"]
    assert sorted(images) == list(range(steps + 1))
    with AnyReader([run.mcap]) as bag:
        conns = [c for c in bag.connections if c.topic == "/camera/color/image_raw"]
        recorded = [
            np.asarray(bag.deserialize(raw, c.msgtype).data).tobytes()
            for c, _, raw in bag.messages(connections=conns)
        ]  # fmt: skip
    # The same frames as the MCAP has, pixel for pixel, in step order.
    for k in range(steps + 1):
        pixels = images[k].values.flatten().to_numpy(zero_copy_only=False)
        assert pixels.tobytes() == recorded[k], f"frame {k}"

    driven = cols["/world/route/driven"]
    last = driven[max(driven)].as_py()[0]
    final = run.summary["final_pose"]
    assert last[-1][:2] == pytest.approx(final[:2], abs=1e-3)
    assert len(last) == steps + 1
    halts = [cell.as_py() for cell in cols["/log/halts"].values()]
    assert len(halts) == run.summary["halts"] and run.door in halts[0][0]


def test_an_rrd_path_under_a_file_is_refused(tmp_path: Path) -> None:
    from haltnav_agent.record.rerun_view import RerunView

    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="file"):
        RerunView(tmp_path / "file" / "episode.rrd")
