"""A belief written into osmAG tags, and read back: ``--write-map`` and ``NavSession.write_map``.

Every entry becomes one tag whose value is the entry's evidence as compact JSON (source, time,
confidence, expiry, text), so loading the written map restores the belief exactly:

* passages: ``haltnav:belief:passage_closed`` or ``haltnav:belief:passage_open``; a closed one
  is also written ``osmAG:passage_status=closed`` with ``haltnav:closed_reason`` for tools that
  know only those;
* areas: ``haltnav:belief:area_blocked`` / ``area_open``, and one
  ``haltnav:belief:pair_blocked:P1:P2`` / ``pair_open:P1:P2`` per passage pair;
* objects seen: a node at the object (``haltnav:object`` = its name, ``level``, ``haltnav:area``)
  with ``haltnav:belief:object_seen`` (the exact position is in the JSON too). The parser reads
  it back as a map object (:attr:`OsmAGMap.objects`) as well, so a later episode on the written
  map goes straight to it; a mapped object of the same name in the same area is that node, moved.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import IO, Any

from haltnav_agent.errors import MapError
from haltnav_agent.osmag.model import OBJECT_TAG, Node, OsmAGMap
from haltnav_agent.osmag.passages import STATUS_KEY
from haltnav_agent.osmag.projection import LocalProjection
from haltnav_agent.osmag.write import CLOSED_REASON_KEY
from haltnav_agent.planning.belief import BeliefState, Entry

__all__ = ["BELIEF_PREFIX", "OBJECT_TAG", "belief_from_map", "map_with_belief", "write_belief_map"]

BELIEF_PREFIX = "haltnav:belief:"


def _value(e: Entry) -> str:
    d = e.to_dict()
    del d["kind"], d["target"]
    return json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _strip(tags: Mapping[str, str]) -> dict[str, str]:
    return {k: v for k, v in tags.items() if not k.startswith(BELIEF_PREFIX)}


def map_with_belief(m: OsmAGMap, belief: BeliefState) -> tuple[OsmAGMap, dict[str, str]]:
    """A copy of ``m`` whose tags carry ``belief``, and the closed passages with their reasons.

    Tags of an earlier write-back are replaced, so writing a re-loaded map again does not pile
    them up. Object nodes are kept with their ids: a found object moves the node of the same
    name in the same area (mapped, or written before), and a node the belief no longer holds
    stays a map object without belief tags.
    """
    passages = {pid: replace(p, tags=_strip(p.tags)) for pid, p in m.passages.items()}
    areas = {aid: replace(a, tags=_strip(a.tags)) for aid, a in m.areas.items()}
    area_of = {o.node_id: o.area for o in m.objects if o.node_id is not None}
    object_nodes: dict[tuple[str, str], Node] = {}
    nodes: dict[str, Node] = {}
    for nid, n in m.nodes.items():
        if OBJECT_TAG not in n.tags:
            nodes[nid] = n
            continue
        where = (n.tags.get("haltnav:area") or area_of.get(nid, ""), n.tags[OBJECT_TAG])
        object_nodes.setdefault(where, n)
        # A map object either way: one the belief no longer holds keeps its last position.
        nodes[nid] = replace(n, tags=_strip(n.tags))
    closed: dict[str, str] = {}
    proj = LocalProjection(*m.origin)
    numeric = [int(n) for n in m.nodes if n.lstrip("-").isdigit()]
    next_id = min([0, *numeric]) - 1
    for e in belief.entries():
        subject = e.kind.split("_")[0]
        if subject == "passage":
            p = passages[e.target]
            # The status and reason tags are written again from the entry, after it, so a
            # re-written map keeps its tag order.
            kept = {k: v for k, v in p.tags.items() if k not in (STATUS_KEY, CLOSED_REASON_KEY)}
            tags = {**kept, BELIEF_PREFIX + e.kind: _value(e)}
            # Seen open: the file's closed flag (if any) was the prior the evidence overrode.
            passages[e.target] = replace(p, tags=tags, closed=p.closed and e.kind != "passage_open")
            if e.kind == "passage_closed":
                closed[e.target] = e.evidence.reason
        elif subject in ("area", "pair"):
            aid, *pair = e.target.split("|")
            key = BELIEF_PREFIX + e.kind + "".join(f":{q}" for q in pair)
            a = areas[aid]
            areas[aid] = replace(a, tags={**a.tags, key: _value(e)})
        else:
            aid, name = e.target.split("|", 1)
            x, y, _lv = e.evidence.where or (0.0, 0.0, 0)
            lat, lon = proj.to_wgs84(x, y)
            old = object_nodes.get((aid, name))
            attrs: Mapping[str, str] = {} if old is None else old.attrs
            kept = {} if old is None else _strip(old.tags)
            if old is None:
                nid, next_id = str(next_id), next_id - 1
            else:
                nid = old.id
            level = m.areas[aid].level
            tags = {**kept, OBJECT_TAG: name, "haltnav:area": aid}
            if level is not None:
                tags["level"] = level  # without it a node on a stacked floor finds no one room
            nodes[nid] = Node(
                nid, x, y, lat, lon, {**tags, BELIEF_PREFIX + e.kind: _value(e)}, attrs
            )
    return replace(m, passages=passages, areas=areas, nodes=nodes), closed


def write_belief_map(
    m: OsmAGMap, belief: BeliefState, path_or_file: str | Path | IO[bytes] | IO[str]
) -> None:
    """Write ``m`` with every entry of ``belief`` in its tags (see the module docstring).

    Raises:
        OutputError: The path cannot be written (the file that was there is kept).
        UnknownPassage, MapError: The belief names something the map does not have.
    """
    from haltnav_agent.osmag.write import write_osm

    try:
        tagged, closed = map_with_belief(m, belief)
    except KeyError as exc:
        raise MapError(f"the belief names {exc.args[0]!r}, which the map does not have") from None
    write_osm(tagged, path_or_file, closed_passages=closed)


def belief_from_map(m: OsmAGMap, into: BeliefState | None = None) -> BeliefState:
    """The belief a written-back map carries (empty for a map without such tags).

    Raises:
        MapError: A ``haltnav:belief:`` tag is not one this writes (the message names the
            element).
    """
    state = into if into is not None else BeliefState()

    def put(element: str, kind: str, target: str, value: str) -> None:
        try:
            d: dict[str, Any] = json.loads(value)
            if not isinstance(d, dict):
                raise ValueError("not a JSON object")
            state._put(Entry.from_dict({**d, "kind": kind, "target": target}))
        except (ValueError, KeyError, TypeError, RecursionError) as exc:
            raise MapError(
                f"bad belief tag {BELIEF_PREFIX}{kind}: {exc}; remove the tag or write the map "
                "again with --write-map",
                element_id=element,
            ) from None

    for p in m.passages.values():
        for k, v in p.tags.items():
            if k.startswith(BELIEF_PREFIX):
                put(p.id, k[len(BELIEF_PREFIX) :], p.id, v)
    for a in m.areas.values():
        for k, v in a.tags.items():
            if k.startswith(BELIEF_PREFIX):
                kind, *pair = k[len(BELIEF_PREFIX) :].split(":")
                put(a.id, kind, "|".join([a.id, *pair]), v)
    for n in m.nodes.values():
        if OBJECT_TAG in n.tags:
            for k, v in n.tags.items():
                if k.startswith(BELIEF_PREFIX):
                    target = f"{n.tags.get('haltnav:area', '')}|{n.tags[OBJECT_TAG]}"
                    put(n.id, k[len(BELIEF_PREFIX) :], target, v)
    return state
