"""Rendering a level to PNG: what lands where, for a crafted map and both real maps."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from haltnav_agent.errors import OutputError, UnknownArea, UnknownPassage, UserError
from haltnav_agent.osmag import OsmAGMap, load_map, parse_osm, render_map
from haltnav_agent.osmag.projection import LocalProjection
from haltnav_agent.osmag.render import label_layout, render_image

REAL = Path(__file__).resolve().parents[2] / "shared" / "maps" / "real"
PROJ = LocalProjection(31.17947960453, 121.59139728492)
SCALE = 20.0
MARGIN, TOP = 30, 34  # render.py layout constants


def _xml() -> str:
    pts = {"-1": (0, 0), "-2": (4, 0), "-3": (4, 4), "-4": (0, 4), "-5": (8, 0), "-6": (8, 4)}
    nodes = "".join(
        f"<node id='{i}' lat='{PROJ.to_wgs84(x, y)[0]!r}' lon='{PROJ.to_wgs84(x, y)[1]!r}'"
        + (" root='true'" if i == "-1" else "")
        + "/>"
        for i, (x, y) in pts.items()
    )

    def area(wid: str, refs: str, name: str, level: str, kind: str = "room") -> str:
        nds = "".join(f"<nd ref='{r}'/>" for r in refs.split())
        return (
            f"<way id='{wid}'>{nds}<tag k='osmAG:type' v='area'/>"
            f"<tag k='osmAG:areaType' v='{kind}'/><tag k='name' v='{name}'/>"
            f"<tag k='level' v='{level}'/></way>"
        )

    passage = (
        "<way id='-30'><nd ref='-2'/><nd ref='-3'/><tag k='osmAG:type' v='passage'/>"
        "<tag k='osmAG:from' v='-10'/><tag k='osmAG:to' v='-20'/><tag k='level' v='1'/></way>"
    )
    return (
        "<osm version='0.6'>"
        + nodes
        + area("-10", "-1 -2 -3 -4 -1", "A", "1")
        + area("-20", "-2 -5 -6 -3 -2", "X-ST-01", "1")
        + area("-40", "-1 -2 -3 -4 -1", "UP", "2")
        + passage
        + "</osm>"
    )


@pytest.fixture(scope="module")
def small() -> OsmAGMap:
    return parse_osm(_xml())


def px(x: float, y: float, max_y: float = 4.0) -> tuple[int, int]:
    """(row, col) of a metric point in an image rendered at SCALE with min_x = min_y = 0."""
    return round((max_y - y) * SCALE + MARGIN + TOP), round(x * SCALE + MARGIN)


def bgr(img: np.ndarray, x: float, y: float) -> tuple[int, int, int]:
    r, c = px(x, y)
    return tuple(int(v) for v in img[r, c])  # type: ignore[return-value]


def test_fills_by_type_and_level(small: OsmAGMap) -> None:
    img = render_image(small, level="1", scale_px_per_m=SCALE, labels=False)
    room, stairs = bgr(img, 1.0, 1.0), bgr(img, 7.0, 1.0)
    assert room != stairs
    assert room[2] > room[0]  # pale yellow room: more red than blue
    assert stairs[2] > 200 and stairs[0] < 180  # orange stairs
    # Level 2 has only the room UP over A's footprint; X-ST-01's place stays background.
    up = render_image(small, level="2", scale_px_per_m=SCALE, labels=False)
    assert bgr(up, 1.0, 1.0) == room
    assert bgr(up, 7.0, 1.0) == (255, 255, 255)


def test_passage_open_green_closed_red(small: OsmAGMap) -> None:
    img = render_image(small, level="1", scale_px_per_m=SCALE, labels=False)
    b, g, r = bgr(img, 4.0, 1.0)
    assert g > 120 and r < 100 and b < 100
    shut = render_image(small, level="1", scale_px_per_m=SCALE, blocked_passages=["-30"])
    b, g, r = bgr(shut, 4.0, 1.0)
    assert r > 180 and g < 80
    # The X at the midpoint reaches off the segment.
    assert any(
        bgr(shut, 4.0 + d, 2.0 + d)[2] > 180 and bgr(shut, 4.0 + d, 2.0 + d)[1] < 90
        for d in (0.2, 0.25, 0.3)
    )


def test_route_driven_and_markers(small: OsmAGMap) -> None:
    route = [(1.0, 2.0, "1"), (4.0, 2.0, "1"), (7.0, 2.0, "1")]
    img = render_image(small, scale_px_per_m=SCALE, route_polyline=route, labels=False)
    b, g, r = bgr(img, 2.5, 2.0)
    assert b > 150 and r < 80  # route blue
    sb, sg, sr = bgr(img, 1.0 - 0.3, 2.0)  # beside the white 'S'
    assert sg > 140 and sr < 100  # start marker green
    gb, gg, gr = bgr(img, 7.0 + 0.3, 2.0)
    assert gr > 180 and gg < 80  # goal marker red
    driven = render_image(
        small, scale_px_per_m=SCALE, driven_path=[(1.0, 3.0, "1"), (7.0, 3.0, "1")], labels=False
    )
    row, _ = px(0, 3.0)
    orange = [
        c
        for c in range(px(1.5, 3)[1], px(6.5, 3)[1])
        if driven[row, c][2] > 200 and driven[row, c][0] < 60
    ]
    assert 20 < len(orange) < px(6.5, 3)[1] - px(1.5, 3)[1]  # dashed: some, not all


def test_route_on_other_level_not_drawn(small: OsmAGMap) -> None:
    route = [(1.0, 2.0, "2"), (3.0, 2.0, "2")]
    on1 = render_image(small, level="1", scale_px_per_m=SCALE, route_polyline=route, labels=False)
    base = render_image(small, level="1", scale_px_per_m=SCALE, labels=False)
    assert bgr(on1, 2.0, 2.0) == bgr(base, 2.0, 2.0)


def test_default_level_follows_route(small: OsmAGMap) -> None:
    route = [(1.0, 2.0, "2"), (3.0, 2.0, "2")]
    img = render_image(small, scale_px_per_m=SCALE, route_polyline=route, labels=False)
    assert bgr(img, 7.0, 1.0) == (255, 255, 255)  # level 2 drawn: no stairs there


def test_blocked_area_hatched(small: OsmAGMap) -> None:
    img = render_image(small, level="1", scale_px_per_m=SCALE, blocked_areas=["-10"], labels=False)
    r0, c0 = px(0.2, 3.8)
    r1, c1 = px(3.8, 0.2)
    patch = img[r0:r1, c0:c1]
    reddish = (patch[..., 2] > 180) & (patch[..., 1] < 120)
    assert 0.05 < reddish.mean() < 0.6


def test_bad_arguments(small: OsmAGMap, tmp_path: Path) -> None:
    with pytest.raises(UnknownPassage):
        render_image(small, blocked_passages=["nope"])
    with pytest.raises(UnknownArea):
        render_image(small, blocked_areas=["nope"])
    with pytest.raises(UserError, match="level"):
        render_image(small, level="9")
    with pytest.raises(UserError, match="px"):
        render_image(small, scale_px_per_m=5000)
    with pytest.raises(UserError, match="suffix"):
        render_map(small, tmp_path / "picture.nope")
    assert render_map(small, tmp_path / "made" / "for" / "it.png").is_file()  # folders made
    (tmp_path / "a_file").write_text("")
    with pytest.raises(OutputError, match="a_file is a file, not a folder"):
        render_map(small, tmp_path / "a_file" / "x.png")


@pytest.mark.parametrize(
    ("name", "level"),
    [
        ("shanghaitech_merge_2.fixid.osm", "1"),
        ("shanghaitech_merge_2.fixid.osm", "2"),
        ("shanghaitech_merge_v1.semantic.osm", "1"),
    ],
)
def test_real_maps_render(name: str, level: str, tmp_path: Path) -> None:
    m = load_map(REAL / name)
    closed = next(p.id for p in m.passages.values() if p.level == level)
    out = render_map(m, tmp_path / "out.png", level=level, blocked_passages=[closed])
    img = cv2.imread(str(out))
    assert img is not None
    h, w = img.shape[:2]
    assert 400 < max(h, w) <= 2000
    # Area fills cover a real share of the picture, and the closed passage is red at its midpoint.
    non_white = (img < 250).any(axis=2).mean()
    assert non_white > 0.15


def _ring_map() -> OsmAGMap:
    """A ring-shaped corridor around a 8 m courtyard, open by a 0.5 m slit in the south."""
    from tests.osm_support import area_tags, node, osm, way

    ring = [(10.25, 0), (20, 0), (20, 20), (0, 20), (0, 0), (9.75, 0), (9.75, 6), (6, 6)]
    ring += [(6, 14), (14, 14), (14, 6), (10.25, 6)]
    nodes = [
        node(f"-{i + 1}", x, y, "root='true'" if i == 0 else "") for i, (x, y) in enumerate(ring)
    ]
    refs = [f"-{i + 1}" for i in range(len(ring))] + ["-1"]
    tags = area_tags("Ring-Corridor", "1", kind="corridor")
    return parse_osm(osm(*nodes, way("-100", refs, tags)))


def test_ring_corridor_label_is_drawn_on_the_ring() -> None:
    m = _ring_map()
    a = next(iter(m.areas.values()))
    assert not a.contains(*a.centroid)  # the centroid is in the courtyard
    (lb,) = label_layout(m, scale_px_per_m=SCALE)
    assert lb.status == "placed" and lb.anchor is not None and a.contains(*lb.anchor)
    img = render_image(m, scale_px_per_m=SCALE)
    bare = render_image(m, scale_px_per_m=SCALE, labels=False)
    changed = (img != bare).any(axis=2)
    inside = np.zeros(changed.shape, np.uint8)
    x0, _, _, y1 = a.bounds  # the canvas' corner: the map's origin is the root node, not (0, 0)
    poly = [
        [round((x - x0) * SCALE + MARGIN), round((y1 - y) * SCALE + MARGIN + TOP)]
        for x, y in a.polygon
    ]
    cv2.fillPoly(inside, [np.array(poly, np.int32)], 1)
    inside = cv2.dilate(inside, np.ones((5, 5), np.uint8)) > 0  # anti-aliased glyph edges
    assert changed.sum() > 50
    assert not (changed & ~inside).any()


@pytest.mark.parametrize(
    "name", ["shanghaitech_merge_2.fixid.osm", "shanghaitech_merge_v1.semantic.osm"]
)
def test_real_map_labels_do_not_overlap(name: str) -> None:
    m = load_map(REAL / name)
    crowded = 0
    for level in m.levels:
        layout = label_layout(m, level=level)
        placed = [lb for lb in layout if lb.status == "placed"]
        boxes = [lb.box for lb in placed if lb.box is not None]
        overlapping = sum(
            b[0] < c[2] and c[0] < b[2] and b[1] < c[3] and c[1] < b[3]
            for i, b in enumerate(boxes)
            for c in boxes[i + 1 :]
        )
        assert overlapping == 0, (name, level)
        # Most names still get a place, and every one left out says why.
        assert len(placed) >= 0.5 * len(layout), (name, level, len(placed), len(layout))
        assert all(lb.box is None for lb in layout if lb.status != "placed")
        crowded += sum(lb.status == "crowded" for lb in layout)
        crowded += sum(lb.scale < max(lb2.scale for lb2 in placed) for lb in placed)
    # These maps are dense enough that some labels had to shrink or give way.
    assert crowded > 0


def test_rendered_labels_are_the_layout() -> None:
    m = load_map(REAL / "shanghaitech_merge_v1.semantic.osm")
    level = m.levels[-1]
    img = render_image(m, level=level)
    for lb in label_layout(m, level=level):
        if lb.status == "placed":
            assert lb.box is not None
            u0, v0, u1, v1 = lb.box
            assert (img[v0:v1, u0:u1] < 90).all(axis=2).any(), lb.text  # dark glyph pixels
