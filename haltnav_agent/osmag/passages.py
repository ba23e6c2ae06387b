"""Building passages: checking their two nodes, resolving both ends, and vetting the geometry."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

from haltnav_agent.osmag.diagnostics import Reporter
from haltnav_agent.osmag.model import Area, Node, Passage
from haltnav_agent.osmag.resolve import AreaIndex, Probe, Resolution
from haltnav_agent.osmag.xmlload import RawWay

__all__ = ["CLOSED_VALUES", "STATUS_KEY", "build_passages"]

STATUS_KEY = "osmAG:passage_status"
CLOSED_VALUES = frozenset({"closed", "blocked"})

ExtraWay = tuple[str, tuple[str, ...], Mapping[str, str], Mapping[str, str]]


def _adjacent(area: Area, a: str, b: str) -> bool:
    ring = area.node_ids[:-1]
    n = len(ring)
    return any({ring[i], ring[(i + 1) % n]} == {a, b} for i in range(n))


def build_passages(
    ways: list[RawWay],
    nodes: Mapping[str, Node],
    index: AreaIndex,
    report: Reporter,
    extra: list[ExtraWay],
) -> tuple[dict[str, Passage], Literal["fix_id", "semantic"]]:
    """Turn passage ways into :class:`Passage` objects; unusable ones go to ``extra``.

    Returns:
        The usable passages by id, and the reference style the file uses (by majority of the
        references that resolved).
    """
    out: dict[str, Passage] = {}
    by_id = by_name = 0
    for way in ways:
        passage, resolutions = _build_one(way, nodes, index, report)
        for r in resolutions:
            by_id += r.by == "id"
            by_name += r.by == "name"
        if passage is None:
            extra.append((way.id, way.refs, dict(way.tags), dict(way.attrs)))
        else:
            out[way.id] = passage
    return out, "semantic" if by_name > by_id else "fix_id"


def _build_one(
    way: RawWay, nodes: Mapping[str, Node], index: AreaIndex, report: Reporter
) -> tuple[Passage | None, list[Resolution]]:
    def fail(kind: str, message: str, value: str | None = None) -> None:
        report.add(
            kind, way.id, message + "; passage ignored", error=True, line=way.line, value=value
        )

    if len(way.refs) != 2:
        fail("passage_node_count", f"passage has {len(way.refs)} nodes, expected 2")
        return None, []
    missing = [r for r in way.refs if r not in nodes]
    if missing:
        fail("missing_node", f"passage uses unknown node(s) {', '.join(missing)}")
        return None, []
    if way.refs[0] == way.refs[1]:
        fail("passage_node_count", "passage uses the same node twice")
        return None, []
    src, dst = way.tags.get("osmAG:from"), way.tags.get("osmAG:to")
    if src is None or dst is None or not src.strip() or not dst.strip():
        fail("missing_reference", "passage lacks osmAG:from or osmAG:to")
        return None, []
    n0, n1 = nodes[way.refs[0]], nodes[way.refs[1]]
    level = way.tags.get("level")
    probes = [Probe(n0.id, (n0.x, n0.y)), Probe(n1.id, (n1.x, n1.y))]
    vertical = src.strip() == dst.strip() and src.strip() not in index.by_id
    # Standard vertical link (osmag.md §7): each node carries the level of its own floor, and
    # each end is then looked up on its node's level.
    l0, l1 = n0.tags.get("level"), n1.tags.get("level")
    per_node = l0 is not None and l1 is not None and l0 != l1
    if vertical and not per_node:
        fail(
            "self_loop",
            f"osmAG:from and osmAG:to are both {src!r} and the nodes do not carry two "
            f"different level tags",
            value=src,
        )
        return None, []
    if per_node:
        res = [
            index.resolve(src, level=l0, probes=[probes[0]]),
            index.resolve(dst, level=l1, probes=[probes[1]]),
        ]
    else:
        res = [
            index.resolve(src, level=level, probes=probes),
            index.resolve(dst, level=level, probes=probes),
        ]
    ok = True
    for value, r in zip((src, dst), res, strict=True):
        if r.status == "resolved":
            continue
        ok = False
        if r.status == "placeholder":
            fail("placeholder_area", f"passage leads to placeholder {value!r}, not an area", value)
        elif r.status == "dangling":
            fail("dangling_reference", f"no area has id or name {value!r}", value)
        else:
            fail(
                "ambiguous_reference",
                f"{value!r} matches areas {', '.join(r.candidates)} even after the level and "
                f"node checks",
                value,
            )
    if not ok:
        return None, res
    a_id, b_id = str(res[0].area_id), str(res[1].area_id)
    if a_id == b_id:
        fail("self_loop", f"both ends resolve to area {a_id}", value=src)
        return None, res
    a, b = index.by_id[a_id], index.by_id[b_id]
    vertical = vertical or _stacked_link(a, b, n0, n1)
    if not vertical:
        _check_geometry(way, a, b, report)
        if a.level is not None and b.level is not None and a.level != b.level:
            report.add(
                "cross_level_passage",
                way.id,
                f"passage joins {a.label!r} (level {a.level}) and {b.label!r} (level {b.level})",
                line=way.line,
            )
    status = way.tags.get(STATUS_KEY, "").strip().lower()
    passage = Passage(
        id=way.id,
        areas=(a_id, b_id),
        node_ids=(n0.id, n1.id),
        segment=((n0.x, n0.y), (n1.x, n1.y)),
        level=level,
        name=way.tags.get("name"),
        closed=status in CLOSED_VALUES,
        tags=dict(way.tags),
        attrs=dict(way.attrs),
        line=way.line,
        vertical=vertical,
    )
    return passage, res


def _stacked_link(a: Area, b: Area, n0: Node, n1: Node) -> bool:
    """A vertical link spelt with two references (way ids, or two names) instead of one name.

    Both ends are stairs or elevators on different levels, and each node carries the level of
    its own end, as add_vertical_passages.py writes them. The names need not match: a file may
    put the floor in the name (``E1-F1-ST-01`` above ``E1-F2-ST-01``).
    """
    return (
        a.is_vertical
        and b.is_vertical
        and a.level != b.level
        and n0.tags.get("level") == a.level
        and n1.tags.get("level") == b.level
    )


def _check_geometry(way: RawWay, a: Area, b: Area, report: Reporter) -> None:
    u, v = way.refs
    off = [x.label for x in (a, b) if u not in x.node_ids or v not in x.node_ids]
    if off:
        report.add(
            "passage_nodes_not_on_polygon",
            way.id,
            f"passage nodes are not both vertices of {' and '.join(map(repr, off))}",
            line=way.line,
        )
        return
    apart = [x.label for x in (a, b) if not _adjacent(x, u, v)]
    if apart:
        report.add(
            "passage_nodes_not_adjacent",
            way.id,
            f"passage nodes are vertices of {' and '.join(map(repr, apart))} but not adjacent",
            line=way.line,
        )
