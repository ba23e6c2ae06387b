"""A tiny builder for crafted osmAG files (XML text), shared by the osmag and CLI tests."""

from __future__ import annotations

from haltnav_agent.osmag.projection import LocalProjection

# The real maps' origin, so crafted files look like theirs.
LAT0, LON0 = 31.17947960453, 121.59139728492
PROJ = LocalProjection(LAT0, LON0)


def node(nid: str, x: float, y: float, extra: str = "", tags: dict[str, str] | None = None) -> str:
    """A node at local ``(x, y)`` metres."""
    lat, lon = PROJ.to_wgs84(x, y)
    body = "".join(f"<tag k='{k}' v='{v}'/>" for k, v in (tags or {}).items())
    return f"<node id='{nid}' lat='{lat!r}' lon='{lon!r}' {extra}>{body}</node>"


def way(wid: str, refs: list[str], tags: dict[str, str]) -> str:
    """A way over ``refs`` with ``tags``."""
    nds = "".join(f"<nd ref='{r}'/>" for r in refs)
    tg = "".join(f"<tag k='{k}' v='{v}'/>" for k, v in tags.items())
    return f"<way id='{wid}'>{nds}{tg}</way>"


def osm(*parts: str) -> str:
    """The document around ``parts``."""
    return "<?xml version='1.0'?>\n<osm version='0.6'>\n" + "\n".join(parts) + "\n</osm>\n"


def square(prefix: str, x0: float, y0: float, size: float = 4.0) -> tuple[list[str], list[str]]:
    """Four corner nodes ``prefix0..3`` and the closed ring over them."""
    return box(prefix, x0, y0, x0 + size, y0 + size)


def box(prefix: str, x0: float, y0: float, x1: float, y1: float) -> tuple[list[str], list[str]]:
    """Corner nodes ``prefix0..3`` of ``[x0,x1]x[y0,y1]`` and the closed ring over them."""
    ids = [f"{prefix}{i}" for i in range(4)]
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [node(i, x, y) for i, (x, y) in zip(ids, pts, strict=True)], [*ids, ids[0]]


def area_tags(name: str, level: str, kind: str = "room", **more: str) -> dict[str, str]:
    """Tags of an area with a height."""
    t = {"osmAG:type": "area", "osmAG:areaType": kind, "name": name, "level": level}
    t["height"] = "3"
    t.update(more)
    return t


def passage_tags(src: str, dst: str, level: str, **more: str) -> dict[str, str]:
    """Tags of a passage."""
    t = {"osmAG:type": "passage", "osmAG:from": src, "osmAG:to": dst, "level": level}
    t.update(more)
    return t
