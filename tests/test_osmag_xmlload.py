"""Secure, bounded XML loading: DTDs in any encoding, non-regular files, element and value budgets.

Tests that could hang on a regression (a FIFO named as a DTD or as the map) run the parser in a
subprocess with a timeout, so that they fail instead.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from haltnav_agent.errors import MapError, UserError
from haltnav_agent.osmag import load_map, parse_osm, xmlload
from haltnav_agent.osmag.validate import validate_map

REPO = Path(__file__).resolve().parents[1]
FIXID = REPO.parent / "shared" / "maps" / "real" / "shanghaitech_merge_2.fixid.osm"
ENCODINGS = ["utf-32", "utf-32-le", "utf-32-be", "utf-16", "utf-16-le", "utf-16-be"]
NEVER = re.compile(rb"(?!)")

# Runs in a child: parse one file, optionally with the byte scan switched off so that only the
# parser options and the docinfo check stand between the file and its DTD. Prints the outcome.
CHILD = textwrap.dedent(
    """
    import json, re, sys
    from haltnav_agent.errors import MapError
    from haltnav_agent.osmag import parse_osm, xmlload
    if sys.argv[2] == "no-sniff":
        xmlload._DTD_RE = xmlload._DTD_RE_WIDE = re.compile(rb"(?!)")
    try:
        m = parse_osm(open(sys.argv[1], "rb").read() if sys.argv[3] == "bytes" else sys.argv[1])
        print(json.dumps({"ok": True, "nodes": len(m.nodes)}))
    except MapError as exc:
        print(json.dumps({"ok": False, "message": exc.message}))
    """
)


def _child(*args: str) -> dict[str, object]:
    try:
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, *args],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            check=False,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"parsing {args[0]} hung (it opened a FIFO)")
    assert proc.returncode == 0, proc.stderr
    out: dict[str, object] = json.loads(proc.stdout)
    return out


def _map_with_doctype(doctype: str, enc: str) -> bytes:
    label = enc.upper().replace("-LE", "LE").replace("-BE", "BE")
    text = (
        f'<?xml version="1.0" encoding="{label}"?>\n{doctype}\n'
        '<osm version="0.6"><node id="-1" lat="0" lon="0" root="true"/></osm>\n'
    )
    return text.encode(enc)


@pytest.mark.parametrize("sniff", ["sniff", "no-sniff"])
@pytest.mark.parametrize("enc", ENCODINGS)
def test_external_dtd_naming_a_fifo_is_refused_without_opening_it(
    tmp_path: Path, enc: str, sniff: str
) -> None:
    fifo = tmp_path / "dtd.fifo"
    os.mkfifo(fifo)
    path = tmp_path / "map.osm"
    path.write_bytes(_map_with_doctype(f'<!DOCTYPE osm SYSTEM "{fifo}">', enc))
    out = _child(str(path), sniff, "path")
    assert out["ok"] is False and "DOCTYPE" in str(out["message"])


@pytest.mark.parametrize("enc", ["utf-32", "utf-16"])
def test_parameter_entity_naming_a_fifo_is_refused_without_opening_it(
    tmp_path: Path, enc: str
) -> None:
    fifo = tmp_path / "ent.fifo"
    os.mkfifo(fifo)
    path = tmp_path / "map.osm"
    doctype = f'<!DOCTYPE osm [<!ENTITY % ext SYSTEM "{fifo}"> %ext;]>'
    path.write_bytes(_map_with_doctype(doctype, enc))
    out = _child(str(path), "no-sniff", "bytes")
    assert out["ok"] is False and "DOCTYPE" in str(out["message"])


@pytest.mark.parametrize("enc", ENCODINGS)
def test_external_dtd_naming_a_local_file_is_not_read(
    tmp_path: Path, enc: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Not a DTD: had the parser read it, it would fail with "Content error in the external subset".
    secret = tmp_path / "secret.txt"
    secret.write_text("SECRET not a DTD\n")
    monkeypatch.setattr(xmlload, "_DTD_RE", NEVER)
    monkeypatch.setattr(xmlload, "_DTD_RE_WIDE", NEVER)
    data = _map_with_doctype(f'<!DOCTYPE osm SYSTEM "{secret}">', enc)
    with pytest.raises(MapError) as info:
        parse_osm(data)
    assert info.value.message == "DOCTYPE declarations are not allowed in map files"


@pytest.mark.parametrize("enc", ["utf-32", "utf-32-le", "utf-32-be"])
def test_doctype_in_utf32_is_caught_by_the_byte_scan_too(enc: str) -> None:
    with pytest.raises(MapError, match="DOCTYPE/ENTITY declarations are not allowed"):
        parse_osm(_map_with_doctype('<!DOCTYPE osm SYSTEM "x.dtd">', enc))


@pytest.mark.parametrize("enc", ENCODINGS)
def test_plain_maps_in_wide_encodings_still_parse(enc: str) -> None:
    m = parse_osm(_map_with_doctype("", enc))
    assert list(m.nodes) == ["-1"]


def test_a_fifo_given_as_the_map_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "map.fifo"
    os.mkfifo(fifo)
    out = _child(str(fifo), "sniff", "path")
    assert out == {"ok": False, "message": f"{fifo}: cannot read map file: not a regular file"}


def test_a_directory_given_as_the_map_is_refused(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="cannot read map file"):
        load_map(tmp_path)


# ---- the element budget ----------------------------------------------------------------------


def _rooms(n: int) -> bytes:
    """A map of ``n`` nodes; its element count is ``n + 1`` (the root)."""
    root = " root='true'"
    nodes = "".join(
        f"<node id='-{i + 1}' lat='0.0' lon='{i * 1e-5}'{root if i == 0 else ''}/>"
        for i in range(n)
    )
    return f"<osm version='0.6'>{nodes}</osm>".encode()


def test_element_budget_counts_every_start_tag() -> None:
    assert len(parse_osm(_rooms(9), max_elements=10).nodes) == 9
    with pytest.raises(MapError) as info:
        parse_osm(_rooms(10), max_elements=10)
    msg = info.value.message
    assert "more than 10 XML elements" in msg
    assert "max_elements" in msg and "HALTNAV_MAX_MAP_ELEMENTS" in msg


def test_element_budget_stops_the_parse_at_the_limit() -> None:
    # Garbage after the budget is never reached: the budget error comes, not a syntax error.
    data = _rooms(50).replace(b"</osm>", b"<node id='x'><<<not xml")
    with pytest.raises(MapError, match="not well-formed"):
        parse_osm(data)
    with pytest.raises(MapError, match="more than 20 XML elements"):
        parse_osm(data, max_elements=20)


def test_element_budget_on_a_real_map_and_through_validate() -> None:
    with pytest.raises(MapError, match="more than 5000 XML elements") as info:
        load_map(FIXID, max_elements=5000)
    assert info.value.path == str(FIXID) and info.value.line is not None
    report = validate_map(FIXID, max_elements=5000)
    assert report.status == "unreadable" and report.exit_code == 2
    assert "max_elements" in report.message
    assert validate_map(FIXID, max_elements=100_000).status == "usable_with_errors"


def test_limits_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HALTNAV_MAX_MAP_ELEMENTS", "10")
    with pytest.raises(MapError, match="more than 10 XML elements"):
        parse_osm(_rooms(10))
    assert len(parse_osm(_rooms(10), max_elements=11).nodes) == 10  # the argument wins
    monkeypatch.setenv("HALTNAV_MAX_MAP_BYTES", "100")
    with pytest.raises(MapError, match="100 byte limit.*HALTNAV_MAX_MAP_BYTES"):
        parse_osm(_rooms(10), max_elements=11)
    monkeypatch.setenv("HALTNAV_MAX_MAP_ELEMENTS", "many")
    with pytest.raises(UserError, match="HALTNAV_MAX_MAP_ELEMENTS='many'"):
        parse_osm(_rooms(1))


def test_long_attribute_values_are_refused_with_the_element() -> None:
    long = "x" * 300
    data = (
        "<osm version='0.6'><node id='-1' lat='0' lon='0' root='true'/>\n"
        f"<node id='-2' lat='0' lon='0'><tag k='name' v='{long}'/></node></osm>"
    ).encode()
    assert parse_osm(data).nodes["-2"].tags["name"] == long
    with pytest.raises(MapError) as info:
        parse_osm(data, max_value_chars=256)
    assert info.value.line == 2
    assert "'v' of <tag> is 300 characters long" in info.value.message
    assert "max_value_chars" in info.value.message


def test_streaming_keeps_top_level_extras_and_line_numbers() -> None:
    data = (
        b"<osm version='0.6'>\n<bounds minlat='0' minlon='0' maxlat='1' maxlon='1'/>\n"
        b"<node id='-1' lat='0' lon='0' root='true'/>\n<relation id='-9'><member ref='-1'/>"
        b"</relation>\n</osm>"
    )
    doc = xmlload.load_xml(data)
    assert [n.line for n in doc.nodes] == [3]
    assert doc.extra_xml == [
        '<bounds minlat="0" minlon="0" maxlat="1" maxlon="1"/>',
        '<relation id="-9"><member ref="-1"/></relation>',
    ]
