"""Room kinds and aliases from tags and names as real buildings write them."""

from __future__ import annotations

import pytest
from planning_support import REAL_MAPS as REAL

from haltnav_agent.errors import UserError
from haltnav_agent.osmag.kinds import area_kinds, classify_kind, default_kinds, load_kinds
from haltnav_agent.osmag.model import Area
from haltnav_agent.osmag.parse import load_map


def _area(name: str, **tags: str) -> Area:
    return Area("-1", name, "1", "room", ((0, 0), (1, 0), (1, 1)), (), tags={"name": name, **tags})


@pytest.fixture(scope="module")
def fixid():
    return load_map(REAL / "shanghaitech_merge_2.fixid.osm")


@pytest.fixture(scope="module")
def semantic():
    return load_map(REAL / "shanghaitech_merge_v1.semantic.osm")


def _kinds_by_name(m) -> dict[str, str]:
    return {m.areas[aid].label: k.kind for aid, k in area_kinds(m).items()}


def test_real_codes_name_their_kinds(fixid) -> None:
    kinds = _kinds_by_name(fixid)
    assert kinds["E1d-F2-WR"] == kinds["E1d-F2-MR"] == "toilet"  # paired women's/men's rooms
    assert kinds["E1-ST-09"] == "stairs" and kinds["E1-P2"] == "elevator"
    assert kinds["E1b-F1-SHOWER"] == "shower" and kinds["E1b-F1-BAL"] == "balcony"
    assert kinds["E1d-F2-COR-01"] == "corridor" and kinds["E1d-F2-07"] == "room"


def test_real_tags_name_their_kinds(semantic) -> None:
    by_id = area_kinds(semantic)
    toilets = [a for a in semantic.areas.values() if a.tags.get("room") == "toilet"]
    assert toilets and all(by_id[a.id].kind == "toilet" for a in toilets)
    assert {by_id[a.id].source for a in toilets} == {"tag"}


def test_mr_is_a_meeting_room_where_nothing_pairs_it() -> None:
    assert classify_kind(_area("B2-MR")).kind == "meeting_room"
    assert classify_kind(_area("B2-MR"), codes_seen={"WR"}).kind == "toilet"


def test_descriptive_names_take_the_head_noun_and_compounds() -> None:
    assert classify_kind(_area("Staff Kitchen")).kind == "kitchen"
    assert classify_kind(_area("Nurses' Station")).kind == "nurse_station"
    assert classify_kind(_area("Bookshop")).kind == "shop"
    assert classify_kind(_area("Toilet-F2")).kind == "toilet"
    assert classify_kind(_area("Room 12")).kind == "room"
    k = classify_kind(_area("B1-RR-3"))
    assert k.kind == "toilet" and k.source == "code" and "restroom" in k.aliases


def test_a_store_that_sells_is_a_shop_and_a_store_room_stores() -> None:
    # "Stores" once made every "... Store" a storage room: stems of the two kinds met.
    for name in ("Fashion Store", "Bookstore", "Electronics Store"):
        assert classify_kind(_area(name)).kind == "shop", name
    for name in ("Store Room", "Linen Store", "Cleaners Cupboard"):
        assert classify_kind(_area(name)).kind in ("storage", "utility"), name
    assert classify_kind(_area("Cleaners Cupboard")).kind == "utility"
    assert classify_kind(_area("Cycle Store")).kind == "garage"


def test_a_compound_splits_at_its_longest_kind_ending() -> None:
    t = default_kinds()
    assert t.compound_modifier("bookshop") == "book"
    assert t.compound_modifier("bookstor") == "book"  # the stem of "bookstore"
    assert t.compound_modifier("shop") is None and t.compound_modifier("bathroom") is None


def test_a_user_kinds_file_extends_the_table(tmp_path) -> None:
    f = tmp_path / "kinds.toml"
    f.write_text('[sauna]\nlabel = "sauna"\nwords = ["sauna", "steam room"]\ngeneric = true\n')
    table = default_kinds().merged(load_kinds(f))
    assert classify_kind(_area("Steam Room"), table).kind == "sauna"
    assert classify_kind(_area("Steam Room")).kind == "room"
    assert table.is_generic("sauna") and table.is_generic("toilet")


def test_a_bad_kinds_file_names_itself(tmp_path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('[sauna]\ntags = ["no-equals-sign"]\n')
    with pytest.raises(UserError, match="bad.toml.*key=value"):
        load_kinds(f)
    f.write_text("[x\n")
    with pytest.raises(UserError, match="cannot read kinds file"):
        load_kinds(f)
