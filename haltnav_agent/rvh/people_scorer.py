"""RGB-only scorer: people (OpenCV HOG) and floor clutter on the way to the target passage.

Three named terms, each in [0, 1] (1 = nothing in the way); the score is their minimum:

- ``people``: OpenCV's HOG + linear-SVM pedestrian detector
  (``cv2.HOGDescriptor_getDefaultPeopleDetector``, OpenCV 4.x only). A detection counts when it
  overlaps the image columns toward the passage and its feet are not beyond the passage; each one
  multiplies the term by ``1 - penalty`` with ``penalty = min(1, people_base_penalty +
  people_size_gain * box_height / image_height)``, so more people and nearer (larger) people
  score lower.
- ``floor_colour``: the *path floor* is the floor strip the robot would drive over, from
  ``near_m`` to just before the passage and the needed width wide, found by intersecting each
  image row's ray with the floor plane (level camera at ``camera_height_m``). Anything standing
  on that strip hides the floor behind it. Each image row of the strip is one distance ahead;
  the term looks at the share of the way's width that shows none of the floor's colours, takes
  the smallest share over every three consecutive rows and the largest of those over the strip
  (``floor_blockage``), and ramps from 1 at ``blockage_free`` to 0 at ``blockage_full``. An
  obstacle across the way fills its rows however far away it stands. The floor's colours (a
  small palette, since floors are tiled) come from pixels known to be floor, beside the way:
  those whose depth puts them on the floor plane when a depth image is given, else the bottom
  band of the image left and right of the way.
- ``floor_edges``: the density of Canny edges on the path floor in excess of the density on the
  reference floor pixels (tiles and planks have edges of their own), ramping from 1 at
  ``clutter_free`` to 0 at ``clutter_full``.

The floor terms need the floor strip in view (it starts about 1.4 m ahead with the default
camera). HOG is trained on real pedestrians and does not fire on the simulator's cylinder
"people", which the floor terms catch instead. Neither sees a closed door, which is flat and at
the end of the strip: that is the depth scorer's job.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.rvh.geometry import CameraModel, PassageView, passage_view
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = ["Detection", "PeopleClutterScorer", "hog_people_detector"]


@dataclass(frozen=True)
class Detection:
    """A person box in image pixels with the detector's confidence."""

    x: int
    y: int
    w: int
    h: int
    confidence: float


Detector = Callable[[npt.NDArray[np.uint8]], Sequence[Detection]]


def hog_people_detector(
    *, upscale: float = 1.0, win_stride: int = 8, scale: float = 1.05, min_confidence: float = 0.3
) -> Detector:
    """OpenCV's default HOG pedestrian detector, as a function of an RGB image.

    Args:
        upscale: Resize the image by this factor first (people under 128 px tall are missed).
        win_stride: Detection window stride in pixels.
        scale: Image pyramid step.
        min_confidence: Drop detections with a lower SVM margin.

    Raises:
        UserError: The installed OpenCV has no HOG people detector (OpenCV 5 dropped it).
    """
    import cv2

    version = cv2.__version__
    if (
        not hasattr(cv2, "HOGDescriptor_getDefaultPeopleDetector")
        or int(version.split(".")[0]) >= 5
    ):
        raise UserError(
            f"the HOG people detector needs OpenCV 4.x (found {version}; OpenCV 5 dropped "
            "cv2.HOGDescriptor). Install it with: pip install 'opencv-python-headless>=4.8,<5', "
            "or build PeopleClutterScorer(detector=None) for the floor terms only"
        )
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())

    def detect(rgb: npt.NDArray[np.uint8]) -> list[Detection]:
        img: npt.NDArray[Any] = rgb
        if upscale != 1.0:
            img = cv2.resize(rgb, None, fx=upscale, fy=upscale, interpolation=cv2.INTER_LINEAR)
        rects, weights = hog.detectMultiScale(
            img, winStride=(win_stride, win_stride), padding=(16, 16), scale=scale
        )
        out = []
        for (x, y, w, h), c in zip(rects, np.ravel(weights), strict=False):
            if float(c) >= min_confidence:
                k = 1.0 / upscale
                out.append(Detection(int(x * k), int(y * k), int(w * k), int(h * k), float(c)))
        return out

    return detect


class PeopleClutterScorer:
    """People and floor clutter toward the target passage, from the RGB image alone.

    Args:
        detector: A person detector, or a detector's registry name (default ``hog``:
            :func:`hog_people_detector`); ``None`` disables the people term.
        robot_width_m: The robot's width.
        margin_m: Extra width needed (total).
        camera_height_m: Camera height above the floor.
        hfov_deg: Horizontal field of view.
        near_m: The path floor starts this far ahead.
        passage_tolerance_m: The path floor ends this far before the passage (door jambs).
        people_base_penalty: Penalty of any person in the way.
        people_size_gain: Extra penalty per unit of box height / image height.
        colour_tolerance: Per-channel distance (0..255) from the floor colour that still counts
            as floor.
        blockage_free: ``floor_colour`` is 1 while at most this share of the way's width is
            not floor on every three consecutive rows.
        blockage_full: ... and 0 from this share on.
        clutter_free: ``floor_edges`` is 1 up to this excess edge density ...
        clutter_full: ... and 0 from this one on.
        min_floor_pixels: Fewer path-floor pixels than this leave the floor terms unavailable.
        pixel_step: Use every ``pixel_step``-th row and column for the floor terms.
        bottom_band: Without depth, the floor colours come from this bottom fraction of the
            image, beside the way (the floor just ahead of the robot, left and right).
        detector_pad_px: The detector sees the columns toward the passage plus this margin
            each side (people standing elsewhere are not in the way); ``None``: the whole
            image.
        name: The scorer's name.
    """

    def __init__(
        self,
        detector: Detector | None | str = "hog",
        *,
        robot_width_m: float = 0.5,
        margin_m: float = 0.1,
        camera_height_m: float = 0.88,
        hfov_deg: float = 79.0,
        near_m: float = 0.5,
        passage_tolerance_m: float = 0.3,
        people_base_penalty: float = 0.3,
        people_size_gain: float = 1.0,
        colour_tolerance: float = 24.0,
        blockage_free: float = 0.2,
        blockage_full: float = 0.6,
        clutter_free: float = 0.05,
        clutter_full: float = 0.35,
        min_floor_pixels: int = 40,
        pixel_step: int = 2,
        bottom_band: float = 0.08,
        detector_pad_px: int | None = 40,
        name: str = "people",
    ) -> None:
        for lo, hi, what in (
            (clutter_free, clutter_full, "clutter"),
            (blockage_free, blockage_full, "blockage"),
        ):
            if not 0.0 <= lo < hi <= 1.0:
                raise UserError(
                    f"PeopleClutterScorer: need 0 <= {what}_free < {what}_full <= 1, got {lo}, {hi}"
                )
        if pixel_step < 1 or robot_width_m <= 0 or hfov_deg <= 0:
            raise UserError("PeopleClutterScorer: pixel_step >= 1, robot_width_m, hfov_deg > 0")
        if isinstance(detector, str):
            from haltnav_agent.registry import DETECTORS

            self.detector: Detector | None = DETECTORS.build(detector)
        else:
            self.detector = detector
        self.name = name
        self.needed_width_m = robot_width_m + margin_m
        self.camera_height_m = camera_height_m
        self.hfov_deg = hfov_deg
        self.near_m = near_m
        self.passage_tolerance_m = passage_tolerance_m
        self.people_base_penalty = people_base_penalty
        self.people_size_gain = people_size_gain
        self.colour_tolerance = colour_tolerance
        self.blockage_free = blockage_free
        self.blockage_full = blockage_full
        self.clutter_free = clutter_free
        self.clutter_full = clutter_full
        self.min_floor_pixels = min_floor_pixels
        self.pixel_step = pixel_step
        self.bottom_band = bottom_band
        self.detector_pad_px = detector_pad_px

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """Score people and clutter in the way to ``snippet``'s passage.

        ``depth`` is optional: it only tells which pixels show the floor, for the floor colours.
        """
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.size == 0:
            return self._neutral(f"expected an (H, W, 3) image, got shape {rgb.shape}")
        view = passage_view(snippet, pose)
        if view.forward_m <= 0.1:
            return self._neutral(f"{view.kind} is not ahead")
        cam = CameraModel(rgb.shape[1], rgb.shape[0], self.hfov_deg, self.camera_height_m)
        terms: dict[str, float] = {}
        evidence: dict[str, Any] = {"passage_distance_m": round(view.distance_m, 3)}
        if self.detector is not None:
            terms["people"], people_ev = self._people_term(rgb, cam, view)
            evidence.update(people_ev)
        floor = self._floor_terms(rgb, depth, cam, view)
        if floor is not None:
            blockage, colour_frac, edge_frac, n_px, source = floor
            terms["floor_colour"] = _ramp_down(blockage, self.blockage_free, self.blockage_full)
            terms["floor_edges"] = _ramp_down(edge_frac, self.clutter_free, self.clutter_full)
            evidence.update(
                floor_blockage=round(blockage, 4),
                floor_colour_fraction=round(colour_frac, 4),
                floor_edge_fraction=round(edge_frac, 4),
                path_floor_pixels=n_px,
                floor_reference=source,
            )
        if not terms:
            return self._neutral("path floor not in view and no person detector", evidence)
        evidence["terms"] = {k: round(v, 4) for k, v in terms.items()}
        worst = min(terms, key=lambda k: terms[k])
        score = terms[worst]
        if score >= 0.5:
            explanation = f"no people or clutter in the way ({worst} {score:.2f})"
        elif worst == "people":
            n = evidence["people_in_way"]
            explanation = f"{n} {'person' if n == 1 else 'people'} in the way ({score:.2f})"
        elif worst == "floor_colour":
            explanation = (
                f"clutter on the path floor: {evidence['floor_blockage']:.0%} of the way's width "
                f"is not floor ({worst} {score:.2f})"
            )
        else:
            explanation = (
                f"clutter on the path floor: {evidence['floor_edge_fraction']:.0%} extra edges "
                f"({worst} {score:.2f})"
            )
        return TraversabilityScore(
            score=float(score), explanation=explanation, scorer=self.name, evidence=evidence
        )

    # -- terms ------------------------------------------------------------------------------

    def _people_term(
        self, rgb: npt.NDArray[np.uint8], cam: CameraModel, view: PassageView
    ) -> tuple[float, dict[str, Any]]:
        assert self.detector is not None
        # Columns toward the passage: the path corridor as seen at the nearer of the passage and
        # 1.5 m (close up, the corridor fills most of the image).
        half = self.needed_width_m / 2.0
        at = max(min(view.distance_m, 1.5), 0.3)
        spread = math.atan2(half, at)
        c_left = cam.column_of_bearing(min(view.bearing + spread, 1.5))
        c_right = cam.column_of_bearing(max(view.bearing - spread, -1.5))
        lo, hi = max(0.0, c_left), min(float(cam.width), c_right)
        x0, x1 = 0, cam.width
        if self.detector_pad_px is not None:
            # Detect in a band round those columns only: a person in the way overlaps them, and
            # the detector's cost grows with the image area. At least 128 px wide (two windows).
            pad = max(self.detector_pad_px, int(0.5 * (128 - (hi - lo))))
            x0, x1 = max(0, int(lo) - pad), min(cam.width, int(math.ceil(hi)) + pad)
        if x1 - x0 < 64:
            return 1.0, {"people_detected": 0, "people_in_way": 0, "people_boxes": []}
        crop = np.ascontiguousarray(rgb[:, x0:x1])
        dets = [Detection(d.x + x0, d.y, d.w, d.h, d.confidence) for d in self.detector(crop)]
        term, in_way = 1.0, []
        for d in dets:
            overlap = max(0.0, min(hi, d.x + d.w) - max(lo, d.x))
            if d.w <= 0 or overlap < 0.3 * d.w:
                continue
            feet_row = d.y + d.h
            if feet_row > cam.cy + 1:
                feet_m = cam.fx * cam.camera_height_m / (feet_row - cam.cy)
                if feet_m > view.distance_m + self.passage_tolerance_m + 0.5:
                    continue  # standing behind the passage, not in the way to it
            size = d.h / cam.height
            term *= 1.0 - min(1.0, self.people_base_penalty + self.people_size_gain * size)
            in_way.append([d.x, d.y, d.w, d.h, round(d.confidence, 3)])
        return term, {
            "people_detected": len(dets),
            "people_in_way": len(in_way),
            "people_boxes": in_way,
        }

    def _floor_terms(
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None,
        cam: CameraModel,
        view: PassageView,
    ) -> tuple[float, float, float, int, str] | None:
        import cv2

        step = self.pixel_step
        slope_x, slope_y, rows, cols = cam.rays(step, step)
        below = slope_y > 1e-6
        # Rows at or above the horizon never meet the floor; 0 keeps them finite and off the path.
        fwd = np.where(below, cam.camera_height_m / np.maximum(slope_y, 1e-6), 0.0)
        left = -slope_x * fwd
        ux, uy = view.forward_m / view.distance_m, view.left_m / view.distance_m
        s = fwd * ux + left * uy
        t = left * ux - fwd * uy
        s_max = view.distance_m - (self.passage_tolerance_m if view.kind == "passage" else 0.3)
        path = below & (s > self.near_m) & (s < s_max) & (np.abs(t) < self.needed_width_m / 2.0)
        n_px = int(path.sum())
        if n_px < self.min_floor_pixels:
            return None
        sub = rgb[rows[0] :: step, cols[0] :: step][: slope_x.shape[0], : slope_x.shape[1]]
        gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
        canny = cv2.Canny(gray, 50, 150)[rows[0] :: step, cols[0] :: step]
        edges = canny[: slope_x.shape[0], : slope_x.shape[1]] > 0
        aside = np.abs(t) > self.needed_width_m / 2.0 + 0.15
        ref, source = self._reference_floor(depth, slope_y, below & aside, step)
        if int(ref.sum()) < self.min_floor_pixels:
            return None
        palette = self._floor_palette(sub[ref])
        diff = np.abs(sub.astype(np.int16)[:, :, None, :] - palette[None, None]).max(axis=3)
        off_floor = (diff.min(axis=2) > self.colour_tolerance) & path
        colour_frac = float(off_floor.sum() / n_px)
        # Per image row (one distance ahead), the share of the corridor's width that is not
        # floor; an obstacle across the way fills its rows however far it stands.
        width_px = path.sum(axis=1)
        per_row = np.where(width_px >= 3, off_floor.sum(axis=1) / np.maximum(width_px, 1), 0.0)
        if per_row.size >= 3:  # three consecutive rows, so that one aliased row is not clutter
            per_row = np.minimum(np.minimum(per_row[:-2], per_row[1:-1]), per_row[2:])
        blockage = float(per_row.max())
        # Only edges beyond the floor's own texture (tiles, planks) count as clutter.
        edge_frac = max(0.0, float(edges[path].mean()) - float(edges[ref].mean()))
        return blockage, colour_frac, edge_frac, n_px, source

    def _reference_floor(
        self,
        depth: npt.NDArray[np.float32] | None,
        slope_y: npt.NDArray[np.float32],
        candidates: npt.NDArray[np.bool_],
        step: int,
    ) -> tuple[npt.NDArray[np.bool_], str]:
        """Pixels known to show the floor, beside the way (an obstacle on it is no reference).

        From depth when given (pixels on the floor plane), else the image's bottom band.
        """
        if depth is not None and depth.shape == (slope_y.shape[0] * step, slope_y.shape[1] * step):
            z = depth[step // 2 :: step, step // 2 :: step][: slope_y.shape[0], : slope_y.shape[1]]
            height = self.camera_height_m - slope_y * z
            return candidates & (z > 0) & (np.abs(height) < 0.03), "depth"
        band = np.zeros_like(candidates)
        band[-max(1, int(round(self.bottom_band * candidates.shape[0]))) :] = True
        return band & candidates, "bottom_band"

    @staticmethod
    def _floor_palette(pixels: npt.NDArray[np.uint8]) -> npt.NDArray[np.int16]:
        """The floor's main colours: 16-level bins holding at least 8% of the floor pixels.

        Several colours, because floors are tiled or textured; at most six.
        """
        q = (pixels >> 4).astype(np.int32)
        key = (q[:, 0] << 8) | (q[:, 1] << 4) | q[:, 2]
        counts = np.bincount(key, minlength=4096)
        order = np.argsort(counts)[::-1][:6]
        keep = [int(k) for k in order if counts[k] >= 0.08 * len(key)] or [int(order[0])]
        return np.array(
            [np.median(pixels[key == k].astype(np.int16), axis=0) for k in keep], dtype=np.int16
        )

    def _neutral(
        self, explanation: str, evidence: dict[str, Any] | None = None
    ) -> TraversabilityScore:
        return TraversabilityScore(
            score=0.5,
            explanation=explanation,
            scorer=self.name,
            evidence=evidence or {},
            status="unavailable",
        )


def _ramp_down(x: float, free: float, full: float) -> float:
    """1 at or below ``free``, 0 at or above ``full``, linear between."""
    return float(1.0 - min(max((x - free) / (full - free), 0.0), 1.0))
