"""``validate_map``: implausible geometry on real maps, and no false alarms on good ones."""

from __future__ import annotations

from pathlib import Path

import pytest
from planning_support import MERGE_2, REAL_MAPS, move_one_vertex

from haltnav_agent.osmag.parse import load_map
from haltnav_agent.osmag.validate import GeometryLimits, geometry_diagnostics, validate_map
from haltnav_agent.resources import bundled_map

BUNDLED = ["home_apartment", "home_bungalow_l", "home_townhouse", "home_studio_loft"]
BUNDLED += ["home_villa", "office_floor"]


def _extents(report_diags: object) -> list[object]:
    return [d for d in report_diags if d.kind == "implausible_extent"]  # type: ignore[attr-defined]


def test_a_vertex_moved_a_kilometre_is_flagged(tmp_path: Path) -> None:
    moved = tmp_path / "moved.osm"
    aid, nid = move_one_vertex(MERGE_2, moved)
    report = validate_map(moved)
    found = _extents(report.diagnostics)
    assert [d.element_id for d in found] == [aid]  # type: ignore[attr-defined]
    d = found[0]
    assert d.severity == "error" and d.line is not None  # type: ignore[attr-defined]
    assert f"vertex {nid} looks misplaced" in d.message  # type: ignore[attr-defined]
    assert "times the median extent" in d.message  # type: ignore[attr-defined]
    # Still usable (exit 0): the parse itself went fine, and the map had errors before.
    assert report.status == "usable_with_errors" and report.exit_code == 0
    strict = validate_map(moved, strict=True)
    assert strict.status == "errors" and strict.exit_code == 1


@pytest.mark.parametrize("path", [*sorted(REAL_MAPS.glob("*.osm")), *BUNDLED])
def test_good_maps_have_no_implausible_geometry(path: Path | str) -> None:
    m = load_map(bundled_map(path) if isinstance(path, str) else path)
    assert geometry_diagnostics(m) == []


def test_level_extent_limit_is_configurable() -> None:
    m = load_map(MERGE_2)
    found = geometry_diagnostics(m, GeometryLimits(max_level_extent_m=150.0))
    assert {d.kind for d in found} == {"implausible_extent"}
    assert all("beyond the 150 m limit" in d.message for d in found)
    # Levels 1 and 2 of the real map are over 150 m on their long side; each names an area.
    assert len(found) >= 2 and all(d.element_id in m.areas for d in found)


def test_sibling_ratio_is_configurable(tmp_path: Path) -> None:
    moved = tmp_path / "moved.osm"
    aid, _ = move_one_vertex(MERGE_2, moved, east=60.0, north=60.0)
    m = load_map(moved)
    assert geometry_diagnostics(m) == []  # about 8 times its siblings: a long hall, plausible
    tight = geometry_diagnostics(m, GeometryLimits(max_sibling_ratio=5.0))
    assert aid in {d.element_id for d in tight}
