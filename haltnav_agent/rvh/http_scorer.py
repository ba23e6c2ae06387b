"""OpenAI-compatible vision scorer: asks a chat-completions server about the frame.

The RGB frame goes in a user message as an ``image_url`` content part holding a base64 PNG data
URL, after the question of ``prompts/vlm_traversability.txt``. Two answer modes:

- ``json`` (default): the model is asked for ``{"traversable": bool, "confidence": float,
  "reason": str}``; the score is ``confidence`` when traversable, else ``1 - confidence``. The
  parser tolerates code fences, prose around the object, string booleans and a bare yes/no.
- ``logprobs``: the model is asked to answer Yes or No and the request asks for
  ``top_logprobs``; the score is ``P(yes) / (P(yes) + P(no))`` over the first token's
  alternatives. Servers that return no logprobs fall back to the text answer.

Failure policy (decided, not an accident): a failed call (connection refused, timeout, HTTP
error, a body that is not a chat completion, an answer that cannot be parsed) never raises into
the executor loop. It returns the neutral score 0.5 with ``status="error"`` and the cause in
``evidence["error"]``, and is counted in :attr:`OpenAIVisionScorer.failures`. The monitor never
halts on a non-``ok`` score, so a dead server degrades RVH to its other terms (collisions, the
depth scorer) instead of stopping the robot on every step or hiding a real blockage behind a
made-up verdict.
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
import re
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BackendError, UserError
from haltnav_agent.rvh.prompting import DEFAULT_PROMPT, load_prompt, render_question
from haltnav_agent.types import DepthImage, Pose, RGBImage, Snippet, TraversabilityScore

__all__ = ["OpenAIVisionScorer", "encode_png_data_url", "parse_verdict", "post_chat"]

_JSON_INSTRUCTION = (
    'Reply with only a JSON object: {"traversable": true or false, "confidence": a number from '
    '0 to 1, "reason": "a few words"}.'
)
_YES = {"yes", "y", "true", "traversable", "free", "clear"}
_NO = {"no", "n", "false", "blocked", "not"}


def encode_png_data_url(rgb: npt.NDArray[np.uint8], max_side: int | None = None) -> str:
    """``data:image/png;base64,...`` of an RGB image, optionally shrunk to ``max_side`` pixels."""
    import cv2

    img: npt.NDArray[Any] = np.ascontiguousarray(rgb, dtype=np.uint8)
    if max_side is not None and max(img.shape[:2]) > max_side:
        k = max_side / max(img.shape[:2])
        img = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise BackendError("PNG encoding failed")
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode("ascii")


def _as_bool(v: Any) -> bool | None:
    if isinstance(v, bool):
        return v
    if isinstance(v, str):
        w = v.strip().lower()
        return True if w in _YES else False if w in _NO else None
    return None


def parse_verdict(text: str) -> tuple[bool, float, str]:
    """``(traversable, confidence, reason)`` from a model's answer.

    Accepts the JSON object (possibly fenced or inside prose, booleans as strings, a missing
    or out-of-range confidence) or an answer that starts with yes/no.

    Raises:
        ValueError: Neither form can be read.
    """
    for m in re.finditer(r"\{.*?\}", text, flags=re.DOTALL):
        try:
            obj = json.loads(m.group(0))
        except json.JSONDecodeError:
            continue
        if not isinstance(obj, dict):
            continue
        trav = _as_bool(obj.get("traversable"))
        if trav is None:
            continue
        try:
            conf = float(obj.get("confidence", 1.0))
        except (TypeError, ValueError):
            conf = 1.0
        conf = min(max(conf if math.isfinite(conf) else 1.0, 0.0), 1.0)
        return trav, conf, str(obj.get("reason", "")).strip()
    m2 = re.search(r'"?traversable"?\s*[:=]\s*"?(true|false)', text, flags=re.IGNORECASE)
    if m2:
        return m2.group(1).lower() == "true", 1.0, ""
    words = re.findall(r"[a-z]+", text.lower())
    if words and _as_bool(words[0]) is not None:
        return bool(_as_bool(words[0])), 1.0, " ".join(words[1:12])
    raise ValueError(f"cannot read a verdict from {text[:80]!r}")


def post_chat(
    url: str, body: dict[str, Any], *, api_key: str | None = None, timeout_s: float = 30.0
) -> dict[str, Any]:
    """POST a chat-completions ``body`` to ``url``; the first choice of the answer.

    Raises:
        BackendError: The server cannot be reached, answers late or with an HTTP error, or the
            body is not a chat completion (the message says which).
    """
    headers = {"Content-Type": "application/json"}
    if api_key:
        headers["Authorization"] = f"Bearer {api_key}"
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers=headers, method="POST"
    )
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:
            raw = resp.read()
    except urllib.error.HTTPError as exc:
        detail = exc.read()[:300].decode("utf-8", "replace")
        with contextlib.suppress(ValueError, KeyError, TypeError):
            detail = json.loads(detail)["error"]["message"]
        raise BackendError(f"HTTP {exc.code}: {detail}") from None
    except (TimeoutError, urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        if isinstance(reason, TimeoutError) or isinstance(exc, TimeoutError):
            raise BackendError(f"no answer within {timeout_s:g} s") from None
        raise BackendError(f"cannot reach {url}: {reason}") from None
    try:
        data = json.loads(raw)
        choice = data["choices"][0]
        if not isinstance(choice, dict):
            raise TypeError
    except (ValueError, KeyError, IndexError, TypeError):
        raise BackendError(f"not a chat completion: {raw[:80]!r}") from None
    return choice


def choice_text(choice: dict[str, Any]) -> str:
    """The text of a chat completion's choice (some servers return content parts)."""
    content = (choice.get("message") or {}).get("content") or ""
    if isinstance(content, list):
        content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
    return str(content)


class VisionChat:
    """An OpenAI-compatible vision chat endpoint: a frame and a question in, the answer out.

    The scorer and the object detector that ask such a server share it.

    Attributes:
        calls: Requests made.
        failures: Requests that failed (each caller says what a failure gives).
        last_error: The cause of the latest failure.
    """

    def __init__(
        self,
        who: str,
        model: str,
        *,
        base_url: str,
        api_key: str | None,
        timeout_s: float,
        max_image_side: int | None,
        max_tokens: int,
    ) -> None:
        if not base_url.startswith(("http://", "https://")):
            raise UserError(f"{who}: base_url must be http(s)://..., got {base_url!r}")
        if not timeout_s > 0:
            raise UserError(f"{who}: timeout_s must be > 0, got {timeout_s}")
        self.model = model
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.api_key = api_key
        self.timeout_s = timeout_s
        self.max_image_side = max_image_side
        self.max_tokens = max_tokens
        self.calls = 0
        self.failures = 0
        self.last_error: str | None = None

    def chat_body(self, rgb: npt.NDArray[np.uint8], question: str) -> dict[str, Any]:
        """A chat-completions request: the question and the frame, greedy."""
        image = {"url": encode_png_data_url(rgb, self.max_image_side)}
        return {
            "model": self.model,
            "messages": [
                {
                    "role": "user",
                    "content": [
                        {"type": "text", "text": question},
                        {"type": "image_url", "image_url": image},
                    ],
                }
            ],
            "temperature": 0,
            "max_tokens": self.max_tokens,
        }

    def ask(self, body: dict[str, Any]) -> dict[str, Any]:
        """POST ``body``; the answer's first choice (see :func:`post_chat` for the errors)."""
        self.calls += 1
        return post_chat(self.url, body, api_key=self.api_key, timeout_s=self.timeout_s)

    def note_failure(self, why: str) -> None:
        """Count a failed request and keep its cause."""
        self.failures += 1
        self.last_error = why


class OpenAIVisionScorer(VisionChat):
    """Scores traversability with any OpenAI-compatible vision chat model.

    Args:
        model: The model name sent in each request.
        base_url: The server's API root, e.g. ``http://127.0.0.1:8000/v1``.
        api_key: Sent as ``Authorization: Bearer ...`` when given.
        timeout_s: Per-request timeout; a slower answer counts as a failure.
        prompt_file: A bundled prompt's name or a path.
        answer: ``json`` or ``logprobs`` (see the module docstring).
        max_image_side: Shrink the frame to this many pixels on its longer side first.
        max_tokens: Answer length limit.
        name: The scorer's name.

    Attributes:
        calls: Requests made.
        failures: Requests that failed (each returned the neutral score with status ``error``).
        last_error: The cause of the latest failure.
    """

    def __init__(
        self,
        model: str,
        *,
        base_url: str,
        api_key: str | None = None,
        timeout_s: float = 30.0,
        prompt_file: str | Path = DEFAULT_PROMPT,
        answer: Literal["json", "logprobs"] = "json",
        max_image_side: int | None = None,
        max_tokens: int = 120,
        name: str = "openai-vision",
    ) -> None:
        super().__init__(
            "OpenAIVisionScorer", model, base_url=base_url, api_key=api_key,
            timeout_s=timeout_s, max_image_side=max_image_side, max_tokens=max_tokens,
        )  # fmt: skip
        if answer not in ("json", "logprobs"):
            raise UserError(
                f"OpenAIVisionScorer: answer must be 'json' or 'logprobs', not {answer!r}"
            )
        self.answer = answer
        self.name = name
        self._template = load_prompt(prompt_file)

    def request_body(
        self, rgb: npt.NDArray[np.uint8], snippet: Snippet, pose: Pose
    ) -> dict[str, Any]:
        """The chat-completions request for this frame."""
        question = render_question(self._template, snippet, pose)
        if self.answer == "json":
            question = f"{question}\n{_JSON_INSTRUCTION}"
        body = self.chat_body(rgb, question)
        if self.answer == "logprobs":
            body.update(logprobs=True, top_logprobs=10, max_tokens=1)
        return body

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """Ask the server; on any failure return the neutral score with ``status="error"``."""
        del depth
        try:
            return self._judge(self.ask(self.request_body(rgb, snippet, pose)))
        except BackendError as exc:
            return self._failed(exc.message)

    # -- internals --------------------------------------------------------------------------

    def _judge(self, choice: dict[str, Any]) -> TraversabilityScore:
        content = choice_text(choice)
        if self.answer == "logprobs":
            probs = self._yes_no_logprobs(choice)
            if probs is not None:
                p_yes, p_no = probs
                s = p_yes / (p_yes + p_no)
                return TraversabilityScore(
                    score=s,
                    explanation=f"server: P(yes)={p_yes:.3f}, P(no)={p_no:.3f} (score {s:.2f})",
                    scorer=self.name,
                    evidence={"p_yes": round(p_yes, 6), "p_no": round(p_no, 6), "answer": content},
                )
        try:
            trav, conf, reason = parse_verdict(content)
        except ValueError as exc:
            raise BackendError(str(exc)) from None
        s = conf if trav else 1.0 - conf
        verdict = "traversable" if trav else "not traversable"
        return TraversabilityScore(
            score=float(s),
            explanation=f"server: {verdict} ({conf:.2f}){': ' + reason if reason else ''}",
            scorer=self.name,
            evidence={"traversable": trav, "confidence": conf, "reason": reason},
        )

    @staticmethod
    def _yes_no_logprobs(choice: dict[str, Any]) -> tuple[float, float] | None:
        try:
            alts = choice["logprobs"]["content"][0]["top_logprobs"]
        except (KeyError, IndexError, TypeError):
            return None
        p_yes = p_no = 0.0
        for alt in alts if isinstance(alts, list) else []:
            try:
                word = str(alt["token"]).strip().lower()
                p = math.exp(float(alt["logprob"]))
            except (KeyError, TypeError, ValueError):
                continue
            if word in ("yes", "y"):
                p_yes += p
            elif word in ("no", "n"):
                p_no += p
        return (p_yes, p_no) if p_yes + p_no > 0 else None

    def _failed(self, why: str) -> TraversabilityScore:
        self.note_failure(why)
        return TraversabilityScore(
            score=0.5,
            explanation=f"vision server failed ({why}); not judging",
            scorer=self.name,
            evidence={"error": why, "failures": self.failures},
            status="error",
        )
