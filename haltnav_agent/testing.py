"""Fakes for tests and for people embedding haltnav_agent: small, real, deterministic.

Everything here has ``__test__ = False`` so pytest does not collect it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from haltnav_agent.agent.llm.fake_openai_server import FakeOpenAIServer, RecordedRequest
from haltnav_agent.agent.llm.scripted import FunctionLLM, LLMRequest, ScriptedLLM
from haltnav_agent.errors import BackendError
from haltnav_agent.promptkit import (
    Cassette,
    CassetteLLM,
    CassetteMismatch,
    PromptState,
    RecordingLLM,
    render_map_prompts,
    render_prompts,
)
from haltnav_agent.types import (
    Action,
    ActionSpace,
    Continue,
    Decision,
    DepthImage,
    Halt,
    Observation,
    Pose,
    RGBImage,
    Snippet,
    Target,
    TraversabilityScore,
    Wait,
)

__all__ = [
    "Cassette",
    "CassetteLLM",
    "CassetteMismatch",
    "PromptState",
    "RecordingLLM",
    "render_map_prompts",
    "render_prompts",
    "FakeOpenAIServer",
    "FunctionLLM",
    "LLMRequest",
    "RecordedRequest",
    "ScriptedLLM",
    "FunctionMonitor",
    "GridWorldBackend",
    "ScriptedPolicy",
    "ScriptedScorer",
    "ScriptedRanker",
    "check_monitor",
    "check_scorer",
    "Wall",
    "box_walls",
    "two_rooms",
]


# ---- backends -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Wall:
    """A vertical wall segment from ``(x0, y0)`` to ``(x1, y1)``, ``height`` metres tall."""

    x0: float
    y0: float
    x1: float
    y1: float
    height: float = 2.5


def box_walls(x0: float, y0: float, x1: float, y1: float, height: float = 2.5) -> list[Wall]:
    """The four walls of an axis-aligned rectangle (a room outline or a box obstacle)."""
    return [
        Wall(x0, y0, x1, y0, height),
        Wall(x1, y0, x1, y1, height),
        Wall(x1, y1, x0, y1, height),
        Wall(x0, y1, x0, y0, height),
    ]


def two_rooms(door_width: float = 0.9, *, closed: bool = False) -> tuple[list[Wall], Snippet]:
    """Two 4 x 4 m rooms side by side with one door, and the snippet that crosses it.

    The rooms span ``x`` 0-4 and 4-8, ``y`` 0-4; the door is centred at ``(4, 2)`` in the wall
    ``x = 4``; the snippet ends at ``(5, 2)``. ``closed`` puts a door panel in the opening.
    """
    lo, hi = 2.0 - door_width / 2.0, 2.0 + door_width / 2.0
    walls = [*box_walls(0.0, 0.0, 8.0, 4.0), Wall(4.0, 0.0, 4.0, lo), Wall(4.0, hi, 4.0, 4.0)]
    if closed:
        walls.append(Wall(4.0, lo, 4.0, hi, 2.1))
    snippet = Snippet(
        "go through the door into the next room",
        Target(5.0, 2.0),
        target_passage="door",
        passage_segment=((4.0, lo), (4.0, hi)),
        from_area="west",
        to_area="east",
        max_steps=200,
    )
    return walls, snippet


class GridWorldBackend:
    """A kinematic backend over wall segments with a ray-cast RGB-D camera.

    The robot is a disk; FORWARD moves it ``forward_m`` along its heading in 5 cm sub-steps and
    stops at the last sub-step that does not touch a wall (``collided`` is then True); turns
    always succeed. Depth is z-depth (along the optical axis) in metres from a level pinhole camera
    at ``camera_height_m`` (the same model as the built-in simulator): walls up to their height,
    the floor below the horizon, 0 where nothing is within ``max_range_m``. RGB is a grey shade of
    depth with a green floor, enough for scorers that only need an image.

    Args:
        walls: The world.
        width: Image width in pixels.
        height: Image height in pixels.
        hfov_deg: Horizontal field of view.
        camera_height_m: Optical centre above the floor.
        robot_radius: Collision radius of the robot.
        action_space: Step sizes and accepted codes.
        max_range_m: Depth range.
        fail_at_step: Raise :class:`BackendError` on this step (fault injection for tests).
    """

    __test__ = False

    def __init__(
        self,
        walls: Iterable[Wall] = (),
        *,
        width: int = 64,
        height: int = 48,
        hfov_deg: float = 79.0,
        camera_height_m: float = 0.88,
        robot_radius: float = 0.2,
        action_space: ActionSpace | None = None,
        max_range_m: float = 10.0,
        fail_at_step: int | None = None,
    ) -> None:
        self.walls: list[Wall] = list(walls)
        self.width, self.height, self.hfov_deg = width, height, hfov_deg
        self.camera_height_m = camera_height_m
        self.robot_radius = robot_radius
        self._action_space = action_space or ActionSpace()
        self.max_range_m = max_range_m
        self.fail_at_step = fail_at_step
        self.pose = Pose(0.0, 0.0)
        self.steps = 0
        self.actions: list[int] = []

    @property
    def action_space(self) -> ActionSpace:
        """The accepted actions and step sizes."""
        return self._action_space

    def add_wall(self, wall: Wall) -> None:
        """Add a wall (an obstacle the map does not know) at run time."""
        self.walls.append(wall)

    def reset(self, pose: Pose) -> Observation:
        """Teleport to ``pose``; raises :class:`BackendError` if it is inside a wall."""
        if self._hits(pose.x, pose.y):
            raise BackendError(f"reset pose ({pose.x:.2f}, {pose.y:.2f}) touches a wall")
        self.pose, self.steps, self.actions = pose, 0, []
        return self._observe(collided=False)

    def step(self, action: int) -> Observation:
        """Execute one action."""
        self.steps += 1
        self.actions.append(action)
        if self.fail_at_step is not None and self.steps >= self.fail_at_step:
            raise BackendError(f"injected backend fault at step {self.steps}")
        if action not in self._action_space.allowed:
            raise BackendError(f"action {action} is not in {self._action_space.allowed}")
        p, collided = self.pose, False
        if action == Action.TURN_LEFT:
            p = Pose(p.x, p.y, p.level, _wrap(p.yaw + self._action_space.turn_rad))
        elif action == Action.TURN_RIGHT:
            p = Pose(p.x, p.y, p.level, _wrap(p.yaw - self._action_space.turn_rad))
        elif action == Action.FORWARD:
            n = max(1, math.ceil(self._action_space.forward_m / 0.05))
            dx = math.cos(p.yaw) * self._action_space.forward_m / n
            dy = math.sin(p.yaw) * self._action_space.forward_m / n
            x, y = p.x, p.y
            for _ in range(n):
                if self._hits(x + dx, y + dy):
                    collided = True
                    break
                x, y = x + dx, y + dy
            p = Pose(x, y, p.level, p.yaw)
        self.pose = p
        return self._observe(collided=collided)

    def _hits(self, x: float, y: float) -> bool:
        return any(_seg_dist(x, y, w.x0, w.y0, w.x1, w.y1) < self.robot_radius for w in self.walls)

    def _observe(self, *, collided: bool) -> Observation:
        depth, floor = self._render(self.pose)
        shade = np.where(depth > 0, 255.0 - np.minimum(depth, 10.0) * 20.0, 30.0).astype(np.uint8)
        rgb = np.stack([shade, shade, shade], axis=-1)
        rgb[floor & (depth > 0)] = (70, 140, 70)
        return Observation(
            rgb=rgb,
            depth=depth,
            pose=self.pose,
            collided=collided,
            step=self.steps,
            hfov_deg=self.hfov_deg,
            info={"camera_height_m": self.camera_height_m, "depth_kind": "z"},
        )

    def render_depth(self, pose: Pose) -> npt.NDArray[np.float32]:
        """The z-depth image seen from ``pose``."""
        return self._render(pose)[0]

    def _render(self, pose: Pose) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_]]:
        w, h = self.width, self.height
        f = (w / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)
        cols = (np.arange(w) - (w - 1) / 2.0) / f
        rows = (np.arange(h) - (h - 1) / 2.0) / f
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        # Ray of column u: forward 1, right cols[u]; its parameter along it is the z-depth.
        dx = c + s * cols
        dy = s - c * cols
        floor_t = np.where(rows > 1e-9, self.camera_height_m / np.maximum(rows, 1e-9), np.inf)
        best = np.broadcast_to(floor_t[:, None], (h, w)).copy()
        if self.walls:
            seg = np.array([[wl.x0, wl.y0, wl.x1, wl.y1, wl.height] for wl in self.walls])
            ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
            ax, ay = seg[:, 0] - pose.x, seg[:, 1] - pose.y
            den = dx[:, None] * ey[None, :] - dy[:, None] * ex[None, :]
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (ax[None, :] * ey[None, :] - ay[None, :] * ex[None, :]) / den
                u = (ax[None, :] * dy[:, None] - ay[None, :] * dx[:, None]) / den
            ok = (np.abs(den) > 1e-12) & (t > 1e-6) & (u >= 0.0) & (u <= 1.0)
            t = np.where(ok, t, np.inf)  # (W, N)
            z = self.camera_height_m - rows[:, None, None] * t[None, :, :]  # (H, W, N)
            covered = (z >= 0.0) & (z <= seg[None, None, :, 4])
            wall_t = np.where(covered, t[None, :, :], np.inf).min(axis=2)
            best = np.minimum(best, wall_t)
        floor = (best == floor_t[:, None]) & np.isfinite(best)
        best[~np.isfinite(best) | (best > self.max_range_m)] = 0.0
        return best.astype(np.float32), floor


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _seg_dist(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    k = 0.0 if ll == 0 else max(0.0, min(1.0, ((px - ax) * ex + (py - ay) * ey) / ll))
    return math.hypot(px - ax - k * ex, py - ay - k * ey)


# ---- policies and monitors -------------------------------------------------------------------


@dataclass
class ScriptedPolicy:
    """Returns queued action chunks in order, then ``then`` forever.

    Attributes:
        chunks: Action lists returned by successive :meth:`act` calls.
        then: What to return once the queue is empty (STOP by default).
        instructions: Every instruction passed to :meth:`reset`, for assertions.
        fail_with: Raise this from :meth:`act` (fault injection).
    """

    chunks: Sequence[Sequence[int]] = ()
    then: Sequence[int] = (Action.STOP,)
    instructions: list[str] = field(default_factory=list)
    fail_with: BaseException | None = None

    __test__ = False

    def __post_init__(self) -> None:
        self._queue: deque[Sequence[int]] = deque(self.chunks)

    def reset(self, instruction: str) -> None:
        """Record the instruction (the queue is not refilled)."""
        self.instructions.append(instruction)

    def act(self, observation: Observation, snippet: Snippet) -> Sequence[int]:
        """The next queued chunk."""
        del observation, snippet
        if self.fail_with is not None:
            raise self.fail_with
        return list(self._queue.popleft()) if self._queue else list(self.then)


@dataclass
class FunctionMonitor:
    """A monitor whose decision comes from ``fn(observation, snippet, calls)``.

    Attributes:
        fn: Decides each step; ``calls`` counts checks since the last reset (1-based).
        checks: Every observation step number checked, for assertions.
    """

    fn: Callable[[Observation, Snippet, int], Decision] = lambda o, s, n: Continue()
    checks: list[int] = field(default_factory=list)
    resets: int = 0

    __test__ = False

    def reset(self, snippet: Snippet) -> None:
        """Forget the previous snippet."""
        del snippet
        self.resets += 1
        self._calls = 0

    def check(self, observation: Observation, snippet: Snippet) -> Decision:
        """Ask ``fn``."""
        self._calls = getattr(self, "_calls", 0) + 1
        self.checks.append(observation.step)
        return self.fn(observation, snippet, self._calls)


# ---- scorers and conformance checks (RVH) ------------------------------------------------------

ScoreFn = Callable[[Snippet, Pose, int], "float | TraversabilityScore"]


class ScriptedRanker:
    """A grounding ranker (``grounding.Ranker``) with scripted scores per room name.

    Args:
        scores: Room name -> score; names not listed score ``default``.
        default: The score of any other name.

    Attributes:
        calls: ``(request, names)`` of every call, for assertions.
    """

    __test__ = False

    def __init__(self, scores: Mapping[str, float], *, default: float = 0.0) -> None:
        self.scores = dict(scores)
        self.default = default
        self.calls: list[tuple[str, tuple[str, ...]]] = []

    def score(self, request: str, names: Sequence[str]) -> list[float]:
        """The scripted score of each name."""
        self.calls.append((request, tuple(names)))
        return [self.scores.get(n, self.default) for n in names]


class ScriptedScorer:
    """A scorer that returns scripted scores: a list in order (the last repeats) or ``fn``.

    Args:
        scores: Scores returned by successive calls, or ``fn(snippet, pose, call)`` (``call`` is
            1-based) returning a float or a full :class:`TraversabilityScore`.
        name: The scorer's name.

    Attributes:
        calls: ``(snippet index, pose)`` of every call, for assertions.
    """

    __test__ = False

    def __init__(self, scores: Sequence[float] | ScoreFn, *, name: str = "scripted") -> None:
        if not callable(scores) and len(scores) == 0:
            raise ValueError("ScriptedScorer needs at least one score")
        self.name = name
        self._scores = scores
        self.calls: list[tuple[int, Pose]] = []

    def score(
        self, rgb: RGBImage, depth: DepthImage | None, snippet: Snippet, pose: Pose
    ) -> TraversabilityScore:
        """The next scripted score."""
        del rgb, depth
        self.calls.append((snippet.index, pose))
        n = len(self.calls)
        if callable(self._scores):
            got = self._scores(snippet, pose, n)
        else:
            got = self._scores[min(n, len(self._scores)) - 1]
        if isinstance(got, TraversabilityScore):
            return got
        return TraversabilityScore(
            score=float(got),
            explanation=f"scripted score {float(got):.2f} (call {n})",
            scorer=self.name,
            evidence={"call": n},
        )


def _check_frames(width: int = 320, height: int = 240) -> list[tuple[str, Observation, Snippet]]:
    """Synthetic frames for the conformance checks: open and closed door, clutter, odd inputs."""
    room = box_walls(-1.0, -2.0, 4.0, 2.0)
    door = ((4.0, -0.45), (4.0, 0.45))
    # Cut a doorway into the east wall (x = 4) and put a corridor behind it.
    walls = [w for w in room if not (w.x0 == 4.0 and w.x1 == 4.0)]
    walls += [Wall(4.0, -2.0, 4.0, -0.45), Wall(4.0, 0.45, 4.0, 2.0), Wall(7.0, -3.0, 7.0, 3.0)]
    snippet = Snippet(
        instruction="go through the door to the east",
        target=Target(4.6, 0.0),
        target_passage="check-door",
        passage_segment=door,
    )
    frames: list[tuple[str, Observation, Snippet]] = []
    scenes = {
        "open door": walls,
        "closed door": [*walls, Wall(4.0, -0.45, 4.0, 0.45, 2.0)],
        "box in the way": [*walls, *box_walls(1.75, -0.25, 2.25, 0.25, 0.5)],
    }
    for label, scene in scenes.items():
        be = GridWorldBackend(scene, width=width, height=height)
        frames.append((label, be.reset(Pose(0.0, 0.0)), snippet))
    be = GridWorldBackend(scenes["open door"], width=width, height=height)
    frames.append(("door behind", be.reset(Pose(0.0, 0.0, yaw=math.pi)), snippet))
    rng = np.random.default_rng(0)
    noise = Observation(
        rgb=rng.integers(0, 256, (height, width, 3), dtype=np.uint8),
        depth=rng.uniform(0.0, 12.0, (height, width)).astype(np.float32),
        pose=Pose(0.0, 0.0),
    )
    frames.append(("noise", noise, snippet))
    goal = Snippet(instruction="go to the goal", target=Target(2.0, 1.0), index=1)
    frames.append(("goal leg without passage", frames[0][1], goal))
    return frames


def _freeze(obs: Observation) -> Observation:
    rgb, depth = obs.rgb.copy(), obs.depth.copy()
    rgb.setflags(write=False)
    depth.setflags(write=False)
    return Observation(rgb=rgb, depth=depth, pose=obs.pose, collided=obs.collided, step=obs.step)


def check_scorer(
    scorer: object, *, deterministic: bool = True, with_depth_none: bool = True
) -> None:
    """Check that ``scorer`` follows the :class:`~haltnav_agent.protocols.Scorer` protocol.

    Calls it on synthetic frames (open and closed door, a box, the passage behind, noise, a leg
    without a passage, no depth) with read-only arrays, and checks the result's types and ranges.
    It checks the contract, not the judgement.

    Args:
        scorer: The scorer to check.
        deterministic: Also require the same score for the same input twice.
        with_depth_none: Also call it with ``depth=None`` (RGB-only robots).

    Raises:
        AssertionError: Naming the frame and what is wrong.
    """
    import json

    from haltnav_agent.protocols import Scorer

    assert isinstance(scorer, Scorer), f"{scorer!r} lacks .name or .score()"
    assert isinstance(scorer.name, str) and scorer.name, "scorer.name must be a non-empty str"
    for label, obs, snippet in _check_frames():
        frozen = _freeze(obs)
        depths: list[npt.NDArray[np.float32] | None] = [frozen.depth]
        if with_depth_none:
            depths.append(None)
        for depth in depths:
            where = f"{scorer.name} on {label!r}{'' if depth is not None else ' without depth'}"
            res = scorer.score(frozen.rgb, depth, snippet, frozen.pose)
            assert isinstance(res, TraversabilityScore), f"{where}: returned {type(res).__name__}"
            assert isinstance(res.score, float | int) and math.isfinite(res.score), (
                f"{where}: score {res.score!r} is not a finite number"
            )
            assert 0.0 <= res.score <= 1.0, f"{where}: score {res.score} outside [0, 1]"
            assert res.status in ("ok", "unavailable", "error"), f"{where}: status {res.status!r}"
            assert isinstance(res.explanation, str) and res.explanation.strip(), (
                f"{where}: empty explanation"
            )
            assert res.scorer == scorer.name, f"{where}: scorer {res.scorer!r} != {scorer.name!r}"
            try:
                json.dumps(dict(res.evidence))
            except (TypeError, ValueError) as exc:
                raise AssertionError(f"{where}: evidence is not JSON-serialisable: {exc}") from None
            if deterministic:
                again = scorer.score(frozen.rgb, depth, snippet, frozen.pose)
                assert again.score == res.score, f"{where}: {res.score} then {again.score}"


def check_monitor(monitor: object) -> None:
    """Check that ``monitor`` follows the :class:`~haltnav_agent.protocols.Monitor` protocol.

    Runs two snippets of synthetic observations (clear, blocked, then repeated collisions),
    resetting in between, and checks every decision's type and every Halt's fields.

    Raises:
        AssertionError: Naming the step and what is wrong.
    """
    from haltnav_agent.protocols import Monitor

    assert isinstance(monitor, Monitor), f"{monitor!r} lacks .reset() or .check()"
    frames = _check_frames()
    for _ in range(2):
        snippet = frames[0][2]
        monitor.reset(snippet)
        script = [f for f in frames if f[2] is snippet]
        for step, (label, obs, snip) in enumerate(script * 2, start=1):
            for collided in (False, True):
                o = _freeze(obs)
                o = Observation(rgb=o.rgb, depth=o.depth, pose=o.pose, collided=collided, step=step)
                d = monitor.check(o, snip)
                where = f"step {step} ({label}, collided={collided})"
                kind = type(d).__name__
                assert isinstance(d, Continue | Halt | Wait), f"{where}: returned {kind}"
                if isinstance(d, Halt):
                    assert d.kind == "halt" and d.halt_kind in ("collision", "visual"), where
                    assert isinstance(d.reason, str) and d.reason.strip(), f"{where}: no reason"
                    assert math.isfinite(d.score), f"{where}: score {d.score!r}"
                    assert d.step == step, f"{where}: halt.step {d.step} != {step}"
                    assert d.passage in (None, snip.target_passage), f"{where}: {d.passage!r}"
                    assert isinstance(d.evidence, Mapping), f"{where}: evidence not a mapping"
                    monitor.reset(snip)
