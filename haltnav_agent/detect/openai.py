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
from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.rvh.http_scorer import encode_png_data_url, post_chat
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


class OpenAIObjectDetector:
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
        if not base_url.startswith(("http://", "https://")):
            raise UserError(
                f"OpenAIObjectDetector: base_url must be http(s)://..., got {base_url!r}"
            )
        if not timeout_s > 0:
            raise UserError(f"OpenAIObjectDetector: timeout_s must be > 0, got {timeout_s}")
        self.model = model
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.api_key = api_key
        self.timeout_s = timeout_s
        self.max_image_side = max_image_side
        self.max_tokens = max_tokens
        self.name = name
        self.calls = 0
        self.failures = 0
        self.last_error: str | None = None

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
        url = encode_png_data_url(observation.rgb, self.max_image_side)
        return {
            "model": self.model,
            "messages": [
                {
                    "role": "user",
                    "content": [
                        {"type": "text", "text": question},
                        {"type": "image_url", "image_url": {"url": url}},
                    ],
                }
            ],
            "temperature": 0,
            "max_tokens": self.max_tokens,
        }

    def detect(self, observation: Observation, names: Sequence[str]) -> DetectionResult:
        """Ask about each name; a failure gives ``status="error"`` and no detections."""
        h, w = observation.rgb.shape[:2]
        k = self._scale(w, h)
        found: list[ObjectDetection] = []
        for name in names:
            self.calls += 1
            try:
                choice = post_chat(
                    self.url,
                    self.request_body(observation, name),
                    api_key=self.api_key,
                    timeout_s=self.timeout_s,
                )
                content = (choice.get("message") or {}).get("content") or ""
                if isinstance(content, list):
                    content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
                present, conf, box = parse_presence(str(content), round(w * k), round(h * k))
            except (BackendError, ValueError) as exc:
                self.failures += 1
                self.last_error = str(exc)
                return DetectionResult(tuple(found), self.name, "error", self.last_error)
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
