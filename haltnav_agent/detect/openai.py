"""An OpenAI-compatible vision model as an object detector: asked for presence and position.

The frame goes in a user message as a PNG data URL (as :mod:`haltnav_agent.rvh.http_scorer`
sends it), with the question: is there a ``<name>`` in this W x H image; reply with JSON
``{"present": bool, "confidence": 0..1, "box": [x0, y0, x1, y1]}`` in pixels (a centre
``[x, y]`` is read too). One request per name. The box gives the bearing, and the depth image in
the box the distance and the map position (:func:`~haltnav_agent.detect.common.detection_from_box`).

Failure policy, as for the vision scorer: a failed call (no server, a timeout, an HTTP error, an
answer that cannot be read) never raises into the search; the result has ``status="error"``
with the cause, no detections, and :attr:`OpenAIObjectDetector.failures` counts it.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from typing import Any

from haltnav_agent.detect.common import detection_from_box
from haltnav_agent.errors import BackendError
from haltnav_agent.rvh.http_scorer import VisionChat, choice_text
from haltnav_agent.types import DetectionResult, ObjectDetection, Observation

__all__ = ["OpenAIObjectDetector", "parse_presence"]

QUESTION = (
    "Is there a {name} in this {w} x {h} pixel image from a robot's camera? Reply with only a "
    'JSON object: {{"present": true or false, "confidence": a number from 0 to 1, "box": '
    "[x0, y0, x1, y1], the {name}'s bounding box in pixels, or null}}."
)


def parse_presence(
    text: str, width: int, height: int
) -> tuple[bool, float, tuple[float, ...] | None]:
    """``(present, confidence, box)`` from a model's answer (fenced or inside prose).

    The box is clipped to the image; a ``[x, y]`` centre becomes a 10 % wide box around it.

    Raises:
        ValueError: No JSON object with ``present`` in the answer.
    """
    for m in re.finditer(r"\{.*?\}", text, flags=re.DOTALL):
        try:
            obj = json.loads(m.group(0))
        except json.JSONDecodeError:
            continue
        if not isinstance(obj, dict) or "present" not in obj:
            continue
        present = obj["present"]
        if isinstance(present, str):
            present = present.strip().lower() in ("true", "yes")
        try:
            conf = float(obj.get("confidence", 1.0))
        except (TypeError, ValueError):
            conf = 1.0
        conf = min(max(conf if math.isfinite(conf) else 1.0, 0.0), 1.0)
        return bool(present), conf, _box(obj.get("box"), width, height)
    raise ValueError(f"no JSON answer with 'present' in {text[:80]!r}")


def _box(raw: Any, width: int, height: int) -> tuple[float, ...] | None:
    if not isinstance(raw, list | tuple) or len(raw) not in (2, 4):
        return None
    try:
        v = [float(x) for x in raw]
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(x) for x in v):
        return None
    if len(v) == 2:
        dx, dy = 0.05 * width, 0.05 * height
        v = [v[0] - dx, v[1] - dy, v[0] + dx, v[1] + dy]
    x0, x1 = sorted((min(max(v[0], 0.0), width - 1.0), min(max(v[2], 0.0), width - 1.0)))
    y0, y1 = sorted((min(max(v[1], 0.0), height - 1.0), min(max(v[3], 0.0), height - 1.0)))
    return (x0, y0, x1, y1)


class OpenAIObjectDetector(VisionChat):
    """Detects objects with any OpenAI-compatible vision chat model.

    Args:
        model: The model name sent in each request.
        base_url: The server's API root, e.g. ``http://127.0.0.1:8000/v1``.
        api_key: Sent as ``Authorization: Bearer ...`` when given.
        timeout_s: Per-request timeout.
        max_image_side: Shrink the frame to this many pixels on its longer side first (the box
            is scaled back).
        max_tokens: Answer length limit.
        name: The detector's name.
    """

    def __init__(
        self,
        model: str,
        *,
        base_url: str,
        api_key: str | None = None,
        timeout_s: float = 30.0,
        max_image_side: int | None = None,
        max_tokens: int = 120,
        name: str = "openai",
    ) -> None:
        super().__init__(
            "OpenAIObjectDetector", model, base_url=base_url, api_key=api_key,
            timeout_s=timeout_s, max_image_side=max_image_side, max_tokens=max_tokens,
        )  # fmt: skip
        self.name = name

    def _scale(self, width: int, height: int) -> float:
        side = max(width, height)
        return (
            self.max_image_side / side
            if self.max_image_side and side > self.max_image_side
            else 1.0
        )

    def request_body(self, observation: Observation, name: str) -> dict[str, Any]:
        """The chat-completions request asking about ``name`` in this frame."""
        h, w = observation.rgb.shape[:2]
        k = self._scale(w, h)
        question = QUESTION.format(name=name, w=round(w * k), h=round(h * k))
        return self.chat_body(observation.rgb, question)

    def detect(self, observation: Observation, names: Sequence[str]) -> DetectionResult:
        """Ask about each name; a failure gives ``status="error"`` and no detections."""
        h, w = observation.rgb.shape[:2]
        k = self._scale(w, h)
        found: list[ObjectDetection] = []
        for name in names:
            try:
                text = choice_text(self.ask(self.request_body(observation, name)))
                present, conf, box = parse_presence(text, round(w * k), round(h * k))
            except (BackendError, ValueError) as exc:
                self.note_failure(str(exc))
                return DetectionResult(tuple(found), self.name, "error", str(exc))
            if not present:
                continue
            if box is None:
                # Present, but the model did not say where: no bearing to trust, no position.
                found.append(
                    ObjectDetection(name, conf, 0.0, (w - 1) / 2.0, level=observation.pose.level)
                )
                continue
            x0, y0, x1, y1 = (v / k for v in box)
            found.append(detection_from_box(observation, name, conf, (x0, y0, x1, y1)))
        found.sort(key=lambda d: -d.confidence)
        return DetectionResult(tuple(found), self.name)
