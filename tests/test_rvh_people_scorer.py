"""PeopleClutterScorer: HOG people term, floor clutter terms, OpenCV version guard."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.geometry import CameraModel
from haltnav_agent.rvh.people_scorer import Detection, PeopleClutterScorer, hog_people_detector
from haltnav_agent.testing import GridWorldBackend, Wall, box_walls, check_scorer
from haltnav_agent.types import Pose, Snippet, Target

W, H = 320, 240
CAM = CameraModel(W, H)
SNIP = Snippet(
    instruction="go through the door",
    target=Target(3.6, 0.0),
    target_passage="p",
    passage_segment=((3.0, -0.45), (3.0, 0.45)),
)


def scene_with_person(dist_m: float, bearing_deg: float) -> npt.NDArray[np.uint8]:
    """A plain wall and floor with a drawn full-body silhouette standing ``dist_m`` ahead.

    The silhouette's size and feet row follow the camera model (a 1.7 m person), so the scorer's
    geometry sees it where it stands. It is a drawing, not a photo: HOG fires on it because the
    outline has pedestrian proportions.
    """
    img = np.zeros((H, W, 3), np.uint8)
    img[: int(CAM.cy)] = (200, 200, 190)
    img[int(CAM.cy) :] = (150, 150, 150)
    feet = CAM.row_of_floor_distance(dist_m)
    h = 1.7 * CAM.fx / dist_m
    top = feet - h
    cx = int(CAM.column_of_bearing(math.radians(bearing_deg)))
    s = h / 8.0
    fg = (40, 40, 40)
    cv2.ellipse(img, (cx, int(top + s * 0.5)), (int(s * 0.38), int(s * 0.5)), 0, 0, 360, fg, -1)
    torso = np.array(
        [
            [cx - int(s * 0.9), int(top + s * 1.2)],
            [cx + int(s * 0.9), int(top + s * 1.2)],
            [cx + int(s * 0.7), int(top + s * 4.2)],
            [cx - int(s * 0.7), int(top + s * 4.2)],
        ]
    )
    cv2.fillPoly(img, [torso], (40, 60, 100))
    for side in (-1, 1):
        arm_top = (cx + side * int(s * 0.9), int(top + s * 1.3))
        cv2.line(img, arm_top, (cx + side * int(s * 1.1), int(top + s * 4)), fg, int(s * 0.35))
        leg_top = (cx + side * int(s * 0.35), int(top + s * 4.1))
        cv2.line(img, leg_top, (cx + side * int(s * 0.5), int(feet)), fg, int(s * 0.5))
    return img


@pytest.fixture(scope="module")
def hog_scorer() -> PeopleClutterScorer:
    return PeopleClutterScorer()


def test_hog_finds_a_silhouette_in_the_way(hog_scorer: PeopleClutterScorer) -> None:
    res = hog_scorer.score(scene_with_person(2.5, 0.0), None, SNIP, Pose(0.0, 0.0))
    assert res.evidence["people_in_way"] == 1, res.evidence
    assert res.evidence["terms"]["people"] < 0.5
    assert res.score < 0.5 and "person in the way" in res.explanation


def test_person_off_to_the_side_is_not_in_the_way(hog_scorer: PeopleClutterScorer) -> None:
    img = scene_with_person(2.5, 28.0)
    whole = PeopleClutterScorer(detector_pad_px=None).score(img, None, SNIP, Pose(0.0, 0.0))
    assert whole.evidence["people_detected"] >= 1  # HOG sees it, but not toward the passage
    assert whole.evidence["people_in_way"] == 0
    assert whole.evidence["terms"]["people"] == 1.0
    band = hog_scorer.score(img, None, SNIP, Pose(0.0, 0.0))  # detects near the way only
    assert band.evidence["people_in_way"] == 0 and band.evidence["terms"]["people"] == 1.0


def test_plain_scene_has_no_people(hog_scorer: PeopleClutterScorer) -> None:
    img = scene_with_person(2.5, 0.0)
    img[:] = (150, 150, 150)
    res = hog_scorer.score(img, None, SNIP, Pose(0.0, 0.0))
    assert res.evidence["people_detected"] == 0 and res.score == 1.0


def test_real_photo_runs_through_hog() -> None:
    # No full-body pedestrian photo ships in any installed package; matplotlib's sample portrait
    # (head and shoulders) is the only real photo of a person, so this checks the plumbing only.
    mpl = pytest.importorskip("matplotlib")
    path = Path(mpl.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    if not path.is_file():
        pytest.skip("matplotlib sample data not installed")
    bgr = cv2.imread(str(path))
    rgb = cv2.resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (W, H))
    dets = hog_people_detector()(rgb)
    assert all(isinstance(d, Detection) for d in dets)
    res = PeopleClutterScorer().score(rgb, None, SNIP, Pose(0.0, 0.0))
    assert 0.0 <= res.score <= 1.0 and res.status == "ok"


def fixed(*dets: Detection) -> Callable[[npt.NDArray[np.uint8]], list[Detection]]:
    """A detector that always reports ``dets``."""
    return lambda rgb: list(dets)


def test_people_term_arithmetic() -> None:
    flat = np.full((H, W, 3), 120, np.uint8)
    pose = Pose(0.0, 0.0)
    feet = int(CAM.row_of_floor_distance(2.0))
    half_h = Detection(140, feet - 120, 40, 120, 1.0)  # box height H / 2, centred, at 2 m
    one = PeopleClutterScorer(detector_pad_px=None, detector=fixed(half_h)).score(
        flat, None, SNIP, pose
    )
    assert one.evidence["terms"]["people"] == pytest.approx(1 - (0.3 + 0.5))
    two = PeopleClutterScorer(detector_pad_px=None, detector=fixed(half_h, half_h)).score(
        flat, None, SNIP, pose
    )
    assert two.evidence["terms"]["people"] == pytest.approx(0.2 * 0.2)
    small = Detection(150, feet - 60, 20, 60, 1.0)
    assert (
        PeopleClutterScorer(detector_pad_px=None, detector=fixed(small))
        .score(flat, None, SNIP, pose)
        .score
        > one.score
    )
    aside = Detection(0, feet - 120, 40, 120, 1.0)
    assert (
        PeopleClutterScorer(detector_pad_px=None, detector=fixed(aside))
        .score(flat, None, SNIP, pose)
        .score
        == 1.0
    )
    # Feet 6 m away: standing behind the door 3 m ahead, not in the way to it.
    far_feet = int(CAM.row_of_floor_distance(6.0))
    behind = Detection(150, far_feet - 50, 20, 50, 1.0)
    assert (
        PeopleClutterScorer(detector_pad_px=None, detector=fixed(behind))
        .score(flat, None, SNIP, pose)
        .score
        == 1.0
    )


def room_frames() -> dict[str, GridWorldBackend]:
    walls = [w for w in box_walls(-1.0, -2.0, 3.0, 2.0) if not (w.x0 == 3.0 and w.x1 == 3.0)]
    walls += [Wall(3.0, -2.0, 3.0, -0.45), Wall(3.0, 0.45, 3.0, 2.0), Wall(6.0, -3.0, 6.0, 3.0)]
    return {
        "open": GridWorldBackend(walls, width=W, height=H),
        "box": GridWorldBackend(
            [*walls, *box_walls(1.5, -0.25, 2.0, 0.25, 0.5)], width=W, height=H
        ),
        "aside": GridWorldBackend([*walls, *box_walls(1.5, 1.2, 2.0, 1.7, 0.5)], width=W, height=H),
    }


def test_floor_clutter_terms() -> None:
    scorer = PeopleClutterScorer(detector=None)
    res = {}
    for label, be in room_frames().items():
        o = be.reset(Pose(-0.5, 0.0))
        res[label] = scorer.score(o.rgb, o.depth, SNIP, o.pose)
    assert res["open"].score == 1.0 and res["aside"].score == 1.0
    assert res["box"].score < 0.5 and "clutter on the path floor" in res["box"].explanation
    assert "people" not in res["box"].evidence["terms"]


def test_unavailable_when_nothing_can_be_judged() -> None:
    scorer = PeopleClutterScorer(detector=None)
    flat = np.full((H, W, 3), 120, np.uint8)
    near = Snippet(
        instruction="x", target=Target(1.2, 0.0), passage_segment=((0.9, -0.4), (0.9, 0.4))
    )
    res = scorer.score(flat, None, near, Pose(0.0, 0.0))  # the path floor starts beyond 0.9 m
    assert res.status == "unavailable" and res.score == 0.5
    bad = scorer.score(np.zeros((H, W), np.uint8), None, SNIP, Pose(0.0, 0.0))
    assert bad.status == "unavailable"


def test_opencv_5_gives_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cv2, "__version__", "5.0.0")
    with pytest.raises(UserError, match=r"needs OpenCV 4\.x \(found 5\.0\.0"):
        hog_people_detector()
    with pytest.raises(UserError, match="opencv-python-headless>=4.8,<5"):
        PeopleClutterScorer()
    PeopleClutterScorer(detector=None)  # the floor terms still work


def test_bad_arguments() -> None:
    with pytest.raises(UserError, match="unknown detector"):
        PeopleClutterScorer("yolo")
    with pytest.raises(UserError, match="clutter_free"):
        PeopleClutterScorer(None, clutter_free=0.5, clutter_full=0.2)


def test_conformance(hog_scorer: PeopleClutterScorer) -> None:
    check_scorer(hog_scorer)
    check_scorer(PeopleClutterScorer(detector=None))
