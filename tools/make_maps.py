"""Regenerate the bundled osmAG maps in maps/ from the floor plans below.

Usage:
    python tools/make_maps.py            # write maps/*.osm and print a summary
    python tools/make_maps.py --check    # exit 1 if a checked-in map differs from its plan
    python tools/make_maps.py --out DIR  # write somewhere else

Coordinates are metres (x east, y north) about a fixed origin; outlines are counter-clockwise.
Every plan is checked for physical consistency (tools/mapgen/check.py) before it is written.
Objects are listed per room below; each is written as an object node (``haltnav:object``) at the
spot ``haltnav_agent.osmag.objects.place_objects`` (seed 0) picks for it (see maps/README.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from mapgen.check import check, cycle_rank
from mapgen.geometry import Building, build, poly, rect
from mapgen.osmxml import to_osm_xml

from haltnav_agent.osmag.objects import place_objects
from haltnav_agent.osmag.parse import parse_osm

MAPS_DIR = Path(__file__).resolve().parents[1] / "maps"


def home_apartment() -> Building:
    """Six rooms off a straight hallway; kitchen and master bedroom each have a second route."""
    b = Building("home_apartment")
    f = b.floor("1", "APT-F1", 2.6)
    f.room("hallway", rect(0, 4, 12, 5.8), "coat rack;shoe cabinet;umbrella stand", corridor=True)
    f.room("living_room", rect(0, 5.8, 5, 10), "sofa;tv;coffee table;bookshelf")
    f.room("kitchen", rect(5, 5.8, 8.5, 10), "fridge;stove;sink;dishwasher")
    f.room("kids_bedroom", rect(8.5, 5.8, 12, 10), "bunk bed;toy box;small desk")
    f.room("study", rect(0, 0, 3.5, 4), "desk;office chair;printer;filing cabinet")
    f.room("bathroom", rect(3.5, 0, 6, 4), "toilet;shower;washbasin;washing machine")
    f.room("master_bedroom", rect(6, 0, 12, 4), "double bed;wardrobe;nightstand;dressing table")
    for room in ("living_room", "kitchen", "kids_bedroom", "study", "bathroom", "master_bedroom"):
        f.door("hallway", room)
    f.opening("kitchen", "living_room", width=1.4)
    f.door("bathroom", "master_bedroom", at=1.0)
    return b


def home_bungalow_l() -> Building:
    """An L-shaped bungalow around an L-shaped hallway; the study has doors on both legs."""
    b = Building("home_bungalow_l")
    f = b.floor("1", "BNG-F1", 2.7)
    hall = poly((0, 5), (20, 5), (20, 7), (2, 7), (2, 17), (0, 17))
    f.room("hallway", hall, "coat rack;shoe cabinet;console table", corridor=True)
    f.room("living_room", rect(0, 0, 8, 5), "sofa;tv;fireplace;armchair")
    f.room("kitchen", rect(8, 0, 13, 5), "fridge;oven;sink;kitchen island")
    f.room("bathroom", rect(13, 0, 16, 5), "toilet;bathtub;washbasin")
    f.room("bedroom_2", rect(16, 0, 20, 5), "single bed;desk;wardrobe")
    f.room("study", rect(2, 7, 10, 11), "desk;computer;bookshelf;printer")
    f.room("bedroom_3", rect(10, 7, 15, 11), "bunk bed;toy box;wardrobe")
    f.room("master_bedroom", rect(15, 7, 20, 11), "double bed;dresser;nightstand;wardrobe")
    f.room("guest_room", rect(2, 11, 10, 17), "sofa bed;luggage rack;ironing board")
    f.room("family_room", rect(0, 17, 10, 21), "piano;aquarium;bean bag")
    for room in ("living_room", "kitchen", "bathroom", "bedroom_2", "bedroom_3"):
        f.door("hallway", room)
    f.door("hallway", "master_bedroom")
    f.door("hallway", "study", at=(6.0, 7.0))
    f.door("hallway", "study", at=(2.0, 9.0))
    f.door("hallway", "guest_room")
    f.door("hallway", "family_room")
    f.opening("living_room", "kitchen", width=1.6)
    return b


def home_townhouse() -> Building:
    """Two floors on a 7 x 12 m plot joined by the stairwell ST-1."""
    b = Building("home_townhouse")
    g = b.floor("1", "TH-F1", 2.7)
    g.room("wc", rect(0, 0, 2, 2), "toilet;washbasin")
    g.room("hallway", rect(0, 2, 2, 9), "coat rack;shoe rack;mirror", corridor=True)
    g.room("ST-1", rect(0, 9, 2, 12), "handrail;stair light", kind="stairs")
    g.room("living_room", rect(2, 0, 7, 6), "sofa;tv;coffee table;floor lamp")
    g.room("kitchen", rect(2, 6, 7, 12), "fridge;stove;sink;dining table")
    for room in ("wc", "ST-1", "living_room", "kitchen"):
        g.door("hallway", room)
    g.opening("living_room", "kitchen", width=1.6)
    u = b.floor("2", "TH-F2", 2.7)
    u.room("landing", rect(0, 0, 2, 9), "linen cupboard;laundry basket", corridor=True)
    u.room("ST-1", rect(0, 9, 2, 12), "handrail;skylight", kind="stairs")
    u.room("bedroom_1", rect(2, 0, 7, 4.5), "double bed;wardrobe;dressing table")
    u.room("bathroom", rect(2, 4.5, 7, 7.5), "toilet;bathtub;washbasin;towel rail")
    u.room("bedroom_2", rect(2, 7.5, 7, 12), "single bed;desk;bookshelf")
    for room in ("ST-1", "bedroom_1", "bathroom", "bedroom_2"):
        u.door("landing", room)
    b.link("ST-1")
    return b


def home_studio_loft() -> Building:
    """One open-plan space in three zones plus a bathroom behind a door."""
    b = Building("home_studio_loft")
    f = b.floor("1", "LOFT-F1", 3.0)
    f.room("living_area", rect(0, 0, 5, 5.5), "sofa;tv;bookshelf;rug")
    f.room("kitchen_area", rect(5, 0, 8, 5.5), "fridge;stove;sink;bar stools")
    f.room("sleeping_area", rect(0, 5.5, 5.5, 9), "bed;wardrobe;nightstand")
    f.room("bathroom", rect(5.5, 5.5, 8, 9), "toilet;shower;washbasin")
    f.opening("living_area", "kitchen_area", width=4.0)
    f.opening("living_area", "sleeping_area", width=3.0)
    f.door("sleeping_area", "bathroom")
    return b


def home_villa() -> Building:
    """Twelve rooms between two parallel corridors that only rooms connect."""
    b = Building("home_villa")
    f = b.floor("1", "VIL-F1", 3.0)
    south, north = "corridor_south", "corridor_north"
    f.room(south, rect(6, 4, 20, 6), "console table;painting;potted plant", corridor=True)
    f.room(north, rect(6, 10, 20, 12), "bench;linen cupboard;family photos", corridor=True)
    f.room("living_room", rect(0, 0, 6, 10), "sofa;tv;fireplace;grand piano")
    f.room("dining_room", rect(0, 10, 6, 16), "dining table;sideboard;chandelier")
    f.room("utility_room", rect(20, 0, 26, 7), "washing machine;dryer;ironing board;boiler")
    f.room("kitchen", rect(20, 7, 26, 16), "fridge;stove;sink;kitchen island;wine rack")
    f.room("bedroom_1", rect(6, 0, 11, 4), "single bed;desk;wardrobe")
    f.room("bathroom", rect(11, 0, 14, 4), "toilet;bathtub;washbasin")
    f.room("bedroom_2", rect(14, 0, 20, 4), "double bed;wardrobe;armchair")
    f.room("study", rect(6, 6, 12, 10), "desk;office chair;printer;filing cabinet")
    f.room("library", rect(12, 6, 20, 10), "bookshelf;reading chair;globe")
    f.room("master_bedroom", rect(6, 12, 12, 16), "king bed;walk-in wardrobe;nightstand;tv")
    f.room("master_bath", rect(12, 12, 15, 16), "bathtub;shower;double sink;toilet")
    f.room("bedroom_3", rect(15, 12, 20, 16), "bunk bed;toy box;desk")
    f.door("living_room", south, width=1.0)
    f.opening("living_room", "dining_room", width=1.8)
    f.door("dining_room", north, width=1.0)
    f.door("utility_room", south, width=1.0)
    f.door("utility_room", "kitchen")
    f.door("kitchen", north, width=1.0)
    for room in ("bedroom_1", "bathroom", "bedroom_2", "study", "library"):
        f.door(south, room)
    for room in ("study", "library", "master_bedroom", "bedroom_3"):
        f.door(north, room)
    f.door("master_bedroom", "master_bath")
    return b


def office_floor() -> Building:
    """A 50 m university floor: two long corridors in five pieces, two cross corridors, a lobby."""
    b = Building("office_floor")
    f = b.floor("3", "F3", 3.2)
    c = [f"F3-COR-0{i}" for i in range(1, 8)]
    f.room(c[0], rect(0, 6, 17, 8.2), "fire extinguisher;notice board", corridor=True)
    f.room(c[1], rect(17, 6, 33, 8.2), "water fountain;bench", corridor=True)
    f.room(c[2], rect(33, 6, 50, 8.2), "trophy cabinet;potted plant", corridor=True)
    f.room(c[3], rect(0, 11.8, 26, 14), "fire extinguisher;poster wall", corridor=True)
    f.room(c[4], rect(26, 11.8, 50, 14), "recycling bins;coat rack", corridor=True)
    f.room(c[5], rect(26, 8.2, 28.2, 11.8), "first aid kit;floor plan sign", corridor=True)
    f.room(c[6], rect(0, 8.2, 2.2, 11.8), "emergency exit sign;defibrillator", corridor=True)
    # Between the corridors.
    f.room("restroom", rect(2.2, 8.2, 8, 11.8), "toilet;urinal;washbasin;hand dryer")
    f.room("printer_room", rect(8, 8.2, 12, 11.8), "printer;photocopier;paper shredder")
    f.room("ST-1", rect(12, 8.2, 15, 11.8), "handrail;fire door", kind="stairs")
    f.room("EL-1", rect(15, 8.2, 17, 11.8), "elevator call button;emergency phone", kind="elevator")
    f.room("kitchenette", rect(17, 8.2, 22, 11.8), "coffee machine;fridge;microwave;sink")
    f.room("storage_room", rect(22, 8.2, 26, 11.8), "shelving;cleaning cart;spare chairs")
    f.room("meeting_room_b", rect(28.2, 8.2, 34, 11.8), "whiteboard;round table;tv screen")
    f.room("server_room", rect(34, 8.2, 42, 11.8), "server rack;air conditioner;ups")
    f.room("lobby", rect(42, 8.2, 50, 11.8), "reception desk;sofa;vending machine")
    # South side.
    f.room("office_301", rect(0, 0, 5, 6), "desk;bookshelf;coat stand")
    f.room("office_302", rect(5, 0, 10, 6), "desk;filing cabinet;potted plant")
    f.room("lab_robotics", rect(10, 0, 20, 6), "robot arm;workbench;3d printer;oscilloscope")
    f.room("office_303", rect(20, 0, 25, 6), "desk;whiteboard;mini fridge")
    f.room("meeting_room_a", rect(25, 0, 33, 6), "conference table;projector;whiteboard")
    f.room("office_304", rect(33, 0, 38, 6), "desk;sofa;poster")
    f.room("office_305", rect(38, 0, 43, 6), "standing desk;desk lamp;bookshelf")
    f.room("lab_vision", rect(43, 0, 50, 6), "camera rig;gpu workstation;calibration board")
    # North side.
    f.room("office_311", rect(0, 14, 5, 20), "desk;armchair;potted plant")
    f.room("office_312", rect(5, 14, 10, 20), "desk;filing cabinet;safe")
    f.room(
        "conference_room", rect(10, 14, 20, 20), "conference table;projector screen;speakerphone"
    )
    f.room("office_313", rect(20, 14, 26, 20), "desk;drawing board;plotter")
    f.room("lab_hci", rect(26, 14, 34, 20), "vr headset;eye tracker;large display")
    f.room("office_314", rect(34, 14, 40, 20), "desk;sofa;aquarium")
    f.room("reading_room", rect(40, 14, 50, 20), "bookshelf;reading lamp;armchair;newspaper rack")

    for a, b_ in ((0, 1), (1, 2), (3, 4), (5, 1), (5, 4), (6, 0), (6, 3)):
        f.opening(c[a], c[b_])
    f.opening("lobby", c[2], width=4.0)
    f.opening("lobby", c[4], width=4.0)
    for room in ("restroom", "printer_room", "EL-1", "office_301", "office_302", "lab_robotics"):
        f.door(c[0], room)
    for room in ("kitchenette", "meeting_room_b", "lab_robotics", "office_303"):
        f.door(c[1], room)
    f.door(c[1], "meeting_room_a", at=26.5)
    f.door(c[1], "meeting_room_a", at=31.5)
    for room in ("server_room", "office_304", "office_305", "lab_vision"):
        f.door(c[2], room)
    for room in ("printer_room", "ST-1", "kitchenette", "storage_room", "office_311", "office_312"):
        f.door(c[3], room)
    f.door(c[3], "conference_room", at=11.5)
    f.door(c[3], "conference_room", at=18.5)
    f.door(c[3], "office_313")
    for room in ("meeting_room_b", "lab_hci", "office_314", "reading_room"):
        f.door(c[4], room)
    return b


# ---- descriptive maps for the grounding goal set (maps/grounding/) ---------------------------
# Rooms carry descriptive names as real buildings sign them, and no object tags: grounding must
# work from names alone there. They live beside the demo maps, not among them.


def _row(f, rooms: list[tuple[str, float]], y0: float, y1: float, corridor: str) -> None:  # noqa: ANN001
    """Rooms side by side from x = 0 between y0 and y1, each with a door to ``corridor``."""
    x = 0.0
    for name, width in rooms:
        kind = (
            "stairs"
            if "Stair" in name
            else "elevator"
            if ("Lift" in name or "Elevator" in name)
            else "room"
        )
        f.room(name, rect(x, y0, x + width, y1), "", kind=kind)
        f.door(corridor, name)
        x += width


def _corridor_floor(
    f, length: float, corridor: str, south: list[tuple[str, float]], north: list[tuple[str, float]]
) -> None:  # noqa: ANN001
    f.room(corridor, rect(0, 6, length, 8.4), "", corridor=True)
    _row(f, south, 0, 6, corridor)
    _row(f, north, 8.4, 14.4, corridor)


def hospital_ward() -> Building:
    """One hospital ward: patient rooms, the nurses' station and clinical rooms off one corridor."""
    b = Building("hospital_ward")
    f = b.floor("1", "Ward 7", 3.0)
    south = [
        ("Patient Room 1", 5),
        ("Patient Room 2", 5),
        ("Patient Room 3", 5),
        ("Patient Room 4", 5),
        ("Accessible Toilet", 3),
        ("Shower Room", 3),
        ("Nurses Station", 6),
        ("Medication Room", 4),
        ("Clean Utility", 4),
        ("Dirty Utility", 4),
        ("Family Lounge", 6),
        ("Patient Room 5", 5),
        ("Patient Room 6", 5),
    ]
    north = [
        ("Ward Reception", 6),
        ("Waiting Area", 6),
        ("Visitor Toilet", 3),
        ("Consultation Room", 5),
        ("Treatment Room", 5),
        ("Staff Room", 6),
        ("Staff Changing", 4),
        ("Linen Store", 4),
        ("Ward Kitchen", 5),
        ("Day Room", 6),
        ("Doctors Office", 5),
        ("Lift", 3),
        ("Stairwell", 2),
    ]
    _corridor_floor(f, 60, "Ward Corridor", south, north)
    return b


def school() -> Building:
    """A two-storey school: classrooms, labs, a dining hall and offices on two corridors."""
    b = Building("school")
    g = b.floor("1", "School Ground Floor", 3.2)
    _corridor_floor(
        g, 60, "Main Corridor",
        [
            ("Main Entrance", 6), ("School Office", 5), ("Head Teachers Office", 5),
            ("Classroom 1", 8), ("Classroom 2", 8), ("Boys Toilets", 3), ("Girls Toilets", 3),
            ("Science Lab", 10), ("Staircase", 3), ("Lift", 3), ("Janitor Closet", 3),
            ("Staff Room", 3),
        ],
        [
            ("Dining Hall", 14), ("School Kitchen", 6), ("Library", 10), ("Music Room", 8),
            ("Art Room", 8), ("Sports Hall", 14),
        ],
    )  # fmt: skip
    u = b.floor("2", "School Upper Floor", 3.2)
    _corridor_floor(
        u, 60, "Upper Corridor",
        [
            ("Classroom 3", 8), ("Classroom 4", 8), ("Classroom 5", 8), ("Toilets", 4),
            ("Computer Lab", 10), ("Teachers Workroom", 6), ("Store Room", 4), ("Staircase", 3),
            ("Lift", 3), ("Copy Room", 6),
        ],
        [
            ("Classroom 6", 8), ("Classroom 7", 8), ("Medical Room", 5), ("Counselling Room", 5),
            ("Meeting Room", 7), ("Physics Lab", 10), ("Chemistry Lab", 10), ("Study Room", 7),
        ],
    )  # fmt: skip
    b.link("Staircase")
    b.link("Lift")
    return b


def hotel_floor() -> Building:
    """A hotel's ground floor (reception, restaurant, gym) and a floor of guest rooms above."""
    b = Building("hotel_floor")
    g = b.floor("1", "Hotel Ground Floor", 3.5)
    _corridor_floor(
        g, 50, "Ground Floor Hall",
        [
            ("Hotel Entrance", 6), ("Front Desk", 6), ("Lobby Lounge", 8), ("Luggage Room", 4),
            ("Restaurant", 12), ("Guest Toilets", 4), ("Business Centre", 5), ("Stairs", 2.5),
            ("Elevators", 2.5),
        ],
        [
            ("Bar", 8), ("Breakfast Room", 10), ("Hotel Kitchen", 8), ("Gym", 10),
            ("Laundry", 6), ("Meeting Room Oak", 4), ("Meeting Room Pine", 4),
        ],
    )  # fmt: skip
    u = b.floor("2", "Hotel Second Floor", 3.0)
    _corridor_floor(
        u, 50, "Guest Corridor",
        [
            ("Room 201", 5), ("Room 202", 5), ("Room 203", 5), ("Room 204", 5),
            ("Ice and Vending", 3), ("Housekeeping", 4), ("Room 205", 5), ("Room 206", 5),
            ("Room 207", 5), ("Linen Room", 3), ("Stairs", 2.5), ("Elevators", 2.5),
        ],
        [
            ("Room 208", 5), ("Room 209", 5), ("Room 210", 5), ("Room 211", 5), ("Room 212", 5),
            ("Room 213", 5), ("Room 214", 5), ("Room 215", 5), ("Guest Laundry", 5),
            ("Roof Terrace", 5),
        ],
    )  # fmt: skip
    b.link("Stairs")
    b.link("Elevators")
    return b


def airport_gates() -> Building:
    """An airport pier airside: five gates, shops, lounges and services off one concourse."""
    b = Building("airport_gates")
    f = b.floor("1", "Pier A", 4.0)
    _corridor_floor(
        f, 80, "Concourse",
        [
            ("Gate A1", 10), ("Gate A2", 10), ("Gate A3", 10), ("West Restrooms", 4),
            ("Family Room", 4), ("Prayer Room", 4), ("Coffee Corner", 8), ("Gate A4", 10),
            ("Gate A5", 10), ("East Restrooms", 4), ("Information Desk", 6),
        ],
        [
            ("Security Checkpoint", 12), ("Duty Free Shop", 10), ("Food Court", 14),
            ("Pharmacy", 5), ("Currency Exchange", 5), ("Business Lounge", 12),
            ("Smoking Room", 4), ("Baggage Services", 8), ("Bookshop", 5), ("Lost and Found", 5),
        ],
    )  # fmt: skip
    return b


# ---- held-out maps (maps/grounding/heldout.jsonl) ---------------------------------------------
# Three more building types, drawn after goals.jsonl was measured and used only by the held-out
# request set, so that the grounder is also measured on buildings its authors did not tune on.


def shopping_mall() -> Building:
    """A two-storey shopping mall: shops, services and a food court around two malls."""
    b = Building("shopping_mall")
    g = b.floor("1", "Mall Ground Floor", 4.5)
    _corridor_floor(
        g, 90, "Ground Floor Mall",
        [
            ("North Entrance", 8), ("Customer Service", 6), ("Supermarket", 20),
            ("Chemist", 6), ("Electronics Store", 12), ("Toilets", 4), ("Baby Change", 3),
            ("Stairs", 3), ("Lift", 3), ("Bank", 6), ("Shoe Shop", 8), ("South Entrance", 8),
        ],
        [
            ("Fashion Store", 14), ("Sports Store", 12), ("Post Office", 6), ("Key Cutting", 4),
            ("Florist", 5), ("Car Park Lobby", 8), ("Opticians", 6), ("Mobile Phone Shop", 6),
            ("Coffee House", 8), ("Security Office", 5),
        ],
    )  # fmt: skip
    u = b.floor("2", "Mall First Floor", 4.5)
    _corridor_floor(
        u, 90, "First Floor Mall",
        [
            ("Food Hall", 20), ("Cinema", 16), ("Toilets", 4), ("Toy Shop", 8),
            ("Bookstore", 8), ("Nail Bar", 3), ("Stairs", 3), ("Lift", 3), ("Hair Salon", 6),
            ("Kids Play Zone", 10),
        ],
        [
            ("Furniture Store", 16), ("Gym", 14), ("Dentist", 6), ("Quiet Room", 4),
            ("Management Office", 6), ("Bowling Alley", 18), ("Ice Cream Parlour", 5),
        ],
    )  # fmt: skip
    b.link("Stairs")
    b.link("Lift")
    return b


def office_hq() -> Building:
    """A company headquarters floor: open-plan desks, meeting rooms named after cities, services."""
    b = Building("office_hq")
    f = b.floor("4", "Level 4", 3.2)
    _corridor_floor(
        f, 80, "Central Corridor",
        [
            ("Reception", 6), ("Visitor Waiting", 5), ("Boardroom", 8), ("Meeting Room Paris", 5),
            ("Meeting Room Tokyo", 5), ("Phone Booth", 2), ("Open Plan Office East", 16),
            ("HR Office", 5), ("Finance Office", 5), ("Wellness Room", 4),
            ("Stairs", 3), ("Lift", 3), ("Cleaners Cupboard", 3),
        ],
        [
            ("Staff Canteen", 14), ("Tea Point", 4), ("Print Area", 4), ("IT Support", 5),
            ("Post Room", 4), ("Server Room", 5), ("Open Plan Office West", 16),
            ("Toilets", 4), ("Showers", 4), ("Bike Room", 5), ("Archive", 6),
        ],
    )  # fmt: skip
    return b


def university_floor() -> Building:
    """A university department on two floors: teaching rooms, labs, offices and student services."""
    b = Building("university_floor")
    g = b.floor("1", "Engineering Building Ground Floor", 3.5)
    _corridor_floor(
        g, 80, "Ground Floor Corridor",
        [
            ("Lecture Theatre", 16), ("Student Services", 6), ("Student Cafe", 10),
            ("Toilets", 4), ("Accessible Toilet", 3), ("Stairs", 3), ("Lift", 3),
            ("Lockers", 4), ("Electronics Workshop", 10), ("Seminar Room G12", 8),
        ],
        [
            ("Computer Cluster", 12), ("Group Study Room", 6), ("Quiet Study Area", 8),
            ("IT Help Desk", 5), ("Mail Room", 4), ("First Aid Room", 4), ("Common Room", 10),
            ("Cycle Store", 5), ("Main Foyer", 10),
        ],
    )  # fmt: skip
    u = b.floor("2", "Engineering Building First Floor", 3.5)
    _corridor_floor(
        u, 80, "First Floor Corridor",
        [
            ("Robotics Lab", 14), ("Materials Lab", 12), ("Toilets", 4), ("Kitchenette", 4),
            ("Department Office", 5), ("Stairs", 3), ("Lift", 3), ("Professor Office 2.10", 4),
            ("Professor Office 2.11", 4), ("PhD Office", 8),
        ],
        [
            ("Seminar Room 2.20", 8), ("Meeting Room", 6), ("Prayer Room", 4),
            ("Printing Room", 4), ("Postgraduate Lounge", 8), ("Electrical Lab", 12),
            ("Store Room", 4), ("Showers", 4),
        ],
    )  # fmt: skip
    b.link("Stairs")
    b.link("Lift")
    return b


GROUNDING_MAPS: dict[str, Callable[[], Building]] = {
    fn.__name__: fn
    for fn in (
        hospital_ward,
        school,
        hotel_floor,
        airport_gates,
        shopping_mall,
        office_hq,
        university_floor,
    )
}


MAPS: dict[str, Callable[[], Building]] = {
    fn.__name__: fn
    for fn in (
        home_apartment,
        home_bungalow_l,
        home_townhouse,
        home_studio_loft,
        home_villa,
        office_floor,
    )
}


def render_all() -> dict[str, tuple[str, str]]:
    """Build and check every plan: ``{stem: (file text, one-line summary)}``.

    The grounding maps' stems carry their folder (``grounding/school``).
    """
    out = {}
    plans = {**MAPS, **{f"grounding/{k}": v for k, v in GROUNDING_MAPS.items()}}
    for stem, plan in plans.items():
        m = build(plan())
        check(m, objects=not stem.startswith("grounding/"))
        levels = sorted({a.key[0] for a in m.areas})
        rooms = sum(1 for a in m.areas if a.parent is not None)
        summary = (
            f"{stem}: {len(m.areas)} areas ({rooms} leaf), {len(m.passages)} passages, "
            f"levels {','.join(levels)}, {cycle_rank(m)} loops"
        )
        text = to_osm_xml(m)
        placed = place_objects(parse_osm(text)).objects
        out[stem] = (to_osm_xml(m, placed) if placed else text, summary)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--out", type=Path, default=MAPS_DIR, help="output folder (default maps/)")
    ap.add_argument("--check", action="store_true", help="only compare with the files in --out")
    args = ap.parse_args(argv)
    stale = []
    for stem, (text, summary) in render_all().items():
        path = args.out / f"{stem}.osm"
        if args.check:
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                stale.append(str(path))
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(summary)
    if stale:
        print("stale maps (run python tools/make_maps.py):", *stale, sep="\n  ", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
