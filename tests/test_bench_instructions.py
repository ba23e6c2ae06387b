"""The benchmark's instruction levels: L2 names the room only where that helps; L2p paraphrases."""

from __future__ import annotations

from haltnav_agent.bench.instructions import instructions_for_route, paraphrase
from haltnav_agent.osmag.parse import load_map
from tests.bench_support import write_building


def test_paraphrase_asks_by_the_need_where_the_words_say_one() -> None:
    assert paraphrase("microwave", "Kitchenette").endswith(
        ("somewhere to heat my lunch.", "somewhere I can heat my lunch.", "I heat my lunch?")
    )
    # The need comes from the prior: what the object serves, else what the room's kind serves.
    assert "brush my teeth" in paraphrase("mirror", "Toilets")
    assert "use the toilet" in paraphrase("hand dryer", "Toilets")
    assert "run an experiment" in paraphrase("calibration board", "lab_vision")  # no gate
    # A name that says nothing of a use is asked for in other words than L2's.
    text = paraphrase("E1d-F2-14", "E1d-F2-14")
    assert "E1d-F2-14" in text and text != "Go to the E1d-F2-14."
    assert paraphrase("E1d-F2-14", "E1d-F2-14") == text  # the same task, the same words


def test_paraphrase_reads_a_user_prior(tmp_path) -> None:
    from haltnav_agent.grounding import load_prior

    f = tmp_path / "p.toml"
    f.write_text('[[entry]]\ncues = ["kiln"]\nasks = ["fire my pots"]\nobjects = { kiln = 1.0 }\n')
    assert "fire my pots" in paraphrase("kiln", "Room 2", prior=load_prior(f))
    # The shipped prior knows no kilns: the object is asked for by name.
    assert "kiln" in paraphrase("kiln", "Room 2")


def test_l2_names_the_room_only_where_the_object_needs_it_and_the_room_is_distinct(
    tmp_path,
) -> None:
    # Two rooms hold a sink: the goal's room (named once on the map) tells them apart.
    m = load_map(write_building(tmp_path / "b.osm", objects={"-11": "sink", "-12": "sink"}))
    route = (["-10", "-12"], ["-21"])
    instr = instructions_for_route(m, *route, (5.0, 1.0), "sink")
    assert instr["L2"] == "Go to the sink in the Lab."
    assert instr["L2p"] == paraphrase("sink", "Lab")
    # A room goal: the room alone.
    assert instructions_for_route(m, *route, (5.0, 1.0), None)["L2"] == "Go to the Lab."


def test_l2_leaves_out_a_room_named_like_others(tmp_path) -> None:
    from tests.bench_support import building_xml

    # The Store is renamed "Lab": "the sink in the Lab" would not say which.
    text = building_xml(objects={"-11": "sink", "-12": "sink"}).replace("'Store'", "'Lab'")
    (tmp_path / "b.osm").write_text(text)
    m = load_map(tmp_path / "b.osm")
    instr = instructions_for_route(m, ["-10", "-12"], ["-21"], (5.0, 1.0), "sink")
    assert instr["L2"] == "Go to the sink."
