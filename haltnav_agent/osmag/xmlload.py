"""Secure, bounded loading of OSM XML into raw nodes and ways, with source line numbers.

Nothing in a map file is ever executed or fetched. Entities are not resolved, and no DTD is
loaded, whatever the file's encoding: the parser runs with ``resolve_entities=False``,
``load_dtd=False``, ``dtd_validation=False`` and ``no_network=True`` (and without lxml's
``collect_ids=False``, which makes libxml2 load the external subset). A file with a ``<!DOCTYPE``
or ``<!ENTITY`` is refused: a byte scan catches it early in UTF-8/16/32, and the parsed
document's ``docinfo`` catches it in any other encoding, before the root element is read.
Only regular files are read (a FIFO or device would block).

Size is not cost, so three limits bound the work and the memory:

- file size: 64 MiB (argument ``max_bytes``, environment ``HALTNAV_MAX_MAP_BYTES``);
- XML elements, every start tag counted (nodes, ways, ``tag``, ``nd`` ...): 1,000,000
  (``max_elements``, ``HALTNAV_MAX_MAP_ELEMENTS``, ``haltnav validate --max-elements``);
- one attribute value: 65,536 characters (``max_value_chars``).

The element budget is checked while parsing: the document is streamed and each top-level element
is dropped once read, so a file over the budget fails at its first element past it, and memory
follows the map, not the XML tree. libxml2's own depth and text-size limits stay on
(``huge_tree=False``). Measured with ``tools/bench_map_limits.py`` (validate, synthetic rooms):
about 13 us of CPU and 0.3 KB of peak memory per element, so a map at the default budget costs
about 15 s and 300 MB; a 64 MB file of 2 million elements is refused after 8 s and 260 MB (it
would take 29 s and 580 MB). The largest real osmAG file here has 18,000 elements. Every failure
becomes a :class:`MapError` that names the limit and how to raise it.
"""

from __future__ import annotations

import io
import os
import re
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from haltnav_agent.errors import MapError
from haltnav_agent.osmag.model import Diagnostic

__all__ = [
    "DEFAULT_MAX_BYTES",
    "DEFAULT_MAX_ELEMENTS",
    "DEFAULT_MAX_VALUE_CHARS",
    "RawDocument",
    "RawNode",
    "RawWay",
    "limit_from_env",
    "load_xml",
    "read_source",
]

DEFAULT_MAX_BYTES = 64 * 1024 * 1024
DEFAULT_MAX_ELEMENTS = 1_000_000
DEFAULT_MAX_VALUE_CHARS = 65_536
ENV_MAX_BYTES = "HALTNAV_MAX_MAP_BYTES"
ENV_MAX_ELEMENTS = "HALTNAV_MAX_MAP_ELEMENTS"

# A DTD can only appear in the prolog, but scanning the whole input is cheap and also catches
# declarations hidden after a comment or a processing instruction. This is the fast path only:
# the parsed document's docinfo is the check that holds for every encoding.
_DTD_RE = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_DTD_RE_WIDE = re.compile(
    b"|".join(
        re.escape(f"<!{word}".encode(enc))
        for word in ("DOCTYPE", "ENTITY")
        for enc in ("utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be")
    )
)
# libxml2's push parser reads a UTF-32 byte order mark as UTF-16's; name the encoding for it.
_UTF32_BOMS = ((b"\xff\xfe\x00\x00", "UTF-32LE"), (b"\x00\x00\xfe\xff", "UTF-32BE"))


@dataclass(frozen=True)
class RawNode:
    """A ``<node>`` as written: coordinates still text, all other attributes kept."""

    id: str
    lat: str | None
    lon: str | None
    tags: dict[str, str]
    attrs: dict[str, str]
    line: int | None


@dataclass(frozen=True)
class RawWay:
    """A ``<way>`` as written: its ``nd`` refs in order, tags and other attributes."""

    id: str
    refs: tuple[str, ...]
    tags: dict[str, str]
    attrs: dict[str, str]
    line: int | None


@dataclass
class RawDocument:
    """The elements of an OSM file, before any osmAG interpretation.

    Attributes:
        header: Attributes of the ``<osm>`` root element.
        nodes: Nodes in file order (duplicates included; the parser decides).
        ways: Ways in file order.
        extra_xml: Other top-level elements (``bounds``, ``relation`` ...) serialised verbatim.
        source: Where the document came from, for messages.
        diagnostics: Problems found at this level (missing ids, duplicate tag keys ...).
    """

    header: dict[str, str]
    nodes: list[RawNode] = field(default_factory=list)
    ways: list[RawWay] = field(default_factory=list)
    extra_xml: list[str] = field(default_factory=list)
    source: str | None = None
    diagnostics: list[Diagnostic] = field(default_factory=list)


def limit_from_env(name: str, default: int) -> int:
    """An integer limit from environment variable ``name``, else ``default``.

    Raises:
        UserError: The variable is set but is not a positive integer.
    """
    from haltnav_agent.errors import UserError

    raw = os.environ.get(name, "").strip()
    if not raw:
        return default
    try:
        value = int(raw.replace("_", ""))
    except ValueError:
        value = 0
    if value <= 0:
        raise UserError(f"{name}={raw!r} is not a positive integer")
    return value


def read_source(source: str | Path | bytes, max_bytes: int) -> tuple[bytes, str | None]:
    """Return ``(data, path)`` for a path, XML text or bytes, refusing inputs over ``max_bytes``.

    A ``str`` whose first non-blank character is ``<`` is XML text; any other ``str`` is a path.

    Raises:
        MapError: The file cannot be read, is not a regular file, or is too large.
    """
    if isinstance(source, bytes | bytearray | memoryview):
        data = bytes(source)
        path = None
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        data = source.encode("utf-8")
        path = None
    else:
        path = str(source)
        data = _read_regular_file(path, max_bytes)
    if len(data) > max_bytes:
        raise MapError(
            f"map is larger than the {max_bytes} byte limit (pass max_bytes, or set "
            f"{ENV_MAX_BYTES}, to raise it)",
            path=path,
        )
    return data, path


def _read_regular_file(path: str, max_bytes: int) -> bytes:
    # O_NONBLOCK: opening a FIFO without a writer would otherwise block before fstat can refuse it.
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise MapError(f"cannot read map file: {exc.strerror or exc}", path=path) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise MapError("cannot read map file: not a regular file", path=path)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read(max_bytes + 1)
    except OSError as exc:
        raise MapError(f"cannot read map file: {exc.strerror or exc}", path=path) from None
    finally:
        os.close(fd)


# collect_ids stays at its default: collect_ids=False sets a libxml2 "load subset" flag that
# makes the parser open the external DTD (a local file, or a FIFO that blocks it forever).
_PARSER_OPTIONS: dict[str, Any] = {
    "resolve_entities": False,
    "no_network": True,
    "load_dtd": False,
    "dtd_validation": False,
    "attribute_defaults": False,
    "huge_tree": False,
    "remove_comments": True,
    "remove_pis": True,
    "recover": False,
}


def _attrs(el: Any, limit: int, path: str | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for k, v in el.attrib.items():
        if len(v) > limit:
            raise MapError(
                f"attribute {k!r} of <{el.tag}> is {len(v)} characters long, over the "
                f"{limit}-character limit (pass max_value_chars to raise it)",
                path=path,
                line=el.sourceline,
                element_id=el.get("id"),
            )
        out[str(k)] = str(v)
    return out


def _check_prolog(root: Any, path: str | None) -> None:
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise MapError("DOCTYPE declarations are not allowed in map files", path=path)
    if root.tag != "osm":
        raise MapError(
            f"root element is <{root.tag}>, expected <osm>", path=path, line=root.sourceline
        )


def load_xml(
    source: str | Path | bytes,
    *,
    max_bytes: int | None = None,
    max_elements: int | None = None,
    max_value_chars: int = DEFAULT_MAX_VALUE_CHARS,
    report: Callable[[Diagnostic], None] | None = None,
) -> RawDocument:
    """Read an OSM file securely into a :class:`RawDocument`.

    Args:
        source: A path, XML text, or bytes.
        max_bytes: Refuse larger inputs (default ``$HALTNAV_MAX_MAP_BYTES`` or 64 MiB).
        max_elements: Refuse documents with more XML elements, counting every start tag
            (default ``$HALTNAV_MAX_MAP_ELEMENTS`` or 1,000,000).
        max_value_chars: Refuse attribute values longer than this.
        report: Called with each diagnostic as it is found (strict mode raises from it).

    Raises:
        MapError: Unreadable, too large, over a limit, not XML, has a DTD or entity declaration,
            or the root element is not ``<osm>``.
    """
    if max_bytes is None:
        max_bytes = limit_from_env(ENV_MAX_BYTES, DEFAULT_MAX_BYTES)
    if max_elements is None:
        max_elements = limit_from_env(ENV_MAX_ELEMENTS, DEFAULT_MAX_ELEMENTS)
    data, path = read_source(source, max_bytes)
    if _DTD_RE.search(data) or _DTD_RE_WIDE.search(data):
        raise MapError(
            "DOCTYPE/ENTITY declarations are not allowed in map files (XXE/entity expansion)",
            path=path,
        )
    encoding = None
    for bom, name in _UTF32_BOMS:
        if data.startswith(bom):
            data, encoding = data[len(bom) :], name
    doc: RawDocument | None = None
    emit: Callable[[Diagnostic], None] = report or (lambda d: None)
    try:
        events = etree.iterparse(
            io.BytesIO(data), events=("start", "end"), encoding=encoding, **_PARSER_OPTIONS
        )
        depth = count = 0
        for event, el in events:
            if event == "start":
                count += 1
                if count > max_elements:
                    raise MapError(
                        f"map has more than {max_elements} XML elements (nodes, ways, tags and "
                        f"nd refs all count); pass max_elements, or set {ENV_MAX_ELEMENTS}, "
                        "to raise the limit",
                        path=path,
                        line=el.sourceline,
                    )
                depth += 1
                if depth == 1:
                    _check_prolog(el, path)
                    doc = RawDocument(header=_attrs(el, max_value_chars, path), source=path)
                    emit = report or doc.diagnostics.append
                continue
            depth -= 1
            if depth == 1 and doc is not None:
                _take(el, doc, emit, max_value_chars, path)
                # Streaming: drop what has been read so memory follows one element, not the file.
                el.clear(keep_tail=False)
                parent = el.getparent()
                while parent is not None and el.getprevious() is not None:
                    del parent[0]
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if isinstance(exc.lineno, int) and exc.lineno > 0 else None
        msg = str(exc.msg or exc).split(", line ")[0].strip()
        raise MapError(f"not well-formed XML: {msg}", path=path, line=line) from None
    except (etree.LxmlError, ValueError, LookupError) as exc:
        raise MapError(f"cannot parse map: {exc}", path=path) from None
    if doc is None:
        raise MapError("empty document", path=path)
    return doc


def _take(
    el: Any, doc: RawDocument, emit: Callable[[Diagnostic], None], limit: int, path: str | None
) -> None:
    """Add one top-level element to ``doc``."""
    if not isinstance(el.tag, str):
        return  # comments, PIs and unresolved entity references carry no map content
    if el.tag not in ("node", "way"):
        doc.extra_xml.append(etree.tostring(el, encoding="unicode", with_tail=False))
        return
    attrs = _attrs(el, limit, path)
    eid = attrs.pop("id", None)
    line = el.sourceline
    if eid is None or not eid.strip():
        emit(
            Diagnostic(
                "missing_id",
                "?",
                f"<{el.tag}> without an id is ignored",
                severity="error",
                line=line,
            )
        )
        return
    tags = _read_tags(el, eid, emit, limit, path)
    if el.tag == "node":
        lat = attrs.pop("lat", None)
        lon = attrs.pop("lon", None)
        doc.nodes.append(RawNode(eid, lat, lon, tags, attrs, line))
    else:
        refs = []
        for nd in el:
            if isinstance(nd.tag, str) and nd.tag == "nd":
                ref = nd.get("ref")
                if ref is not None:
                    if len(ref) > limit:
                        _attrs(nd, limit, path)  # raises, naming the attribute
                    refs.append(str(ref))
        doc.ways.append(RawWay(eid, tuple(refs), tags, attrs, line))


def _read_tags(
    el: Any, eid: str, emit: Callable[[Diagnostic], None], limit: int, path: str | None
) -> dict[str, str]:
    tags: dict[str, str] = {}
    for child in el:
        if not isinstance(child.tag, str) or child.tag != "tag":
            continue
        k = child.get("k")
        v = child.get("v")
        if (k is not None and len(k) > limit) or (v is not None and len(v) > limit):
            _attrs(child, limit, path)  # raises, naming the attribute
        if k is None or v is None:
            emit(
                Diagnostic(
                    "bad_tag",
                    eid,
                    "<tag> without k or v is ignored",
                    line=child.sourceline,
                )
            )
            continue
        if k in tags:
            # JOSM keeps one value per key; the first wins, as in the C++ reader's map insert.
            emit(
                Diagnostic(
                    "duplicate_tag",
                    eid,
                    f"tag {k!r} given twice; keeping {tags[k]!r}, ignoring {v!r}",
                    line=child.sourceline,
                    value=k,
                )
            )
            continue
        tags[str(k)] = str(v)
    return tags
