"""World profiles: how far the simulated robot and its world are from ideal.

A :class:`Profile` is one documented parameter set (``profiles.toml`` beside this module holds
``ideal``, ``realistic`` and ``harsh`` with their sources): actuation noise as habitat-sim's noisy
LoCoBot actions, consumer RGB-D depth and RGB noise, odometry that drifts and is corrected at
doors, and the world's own events (walking people, passable clutter, doors that close after the
plan). :class:`~haltnav_agent.executor.sim.noisy.NoisyBackend` applies one to a simulator;
every draw comes from a seeded generator, so an episode is reproducible.

The functions here are the noise models themselves, pure over arrays and a generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError

__all__ = [
    "PROFILE_NAMES",
    "ActuationNoise",
    "DepthNoise",
    "MotionSample",
    "OdometryNoise",
    "Profile",
    "RgbNoise",
    "WorldEvents",
    "get_profile",
    "noisy_depth",
    "noisy_rgb",
    "odometry_increment",
    "sample_motion",
]

PROFILE_NAMES: tuple[str, ...] = ("ideal", "realistic", "harsh")

MeanStd = tuple[float, float]


@dataclass(frozen=True)
class ActuationNoise:
    """Per-action motion error, habitat-sim's ``pyrobot_noisy_controls`` model.

    Each ``(mean, std)`` pair is a truncated Gaussian (±3 σ) in metres or radians, absolute per
    action, scaled by ``multiplier``; the sign follows the commanded direction (a positive mean
    overshoots), and the along-track (forward) or yaw (turn) error is bounded below by
    ``-0.95`` times the commanded amount, so an action always moves the intended way.
    """

    multiplier: float = 0.0
    forward_along: MeanStd = (0.0, 0.0)
    forward_lateral: MeanStd = (0.0, 0.0)
    forward_yaw: MeanStd = (0.0, 0.0)
    turn_along: MeanStd = (0.0, 0.0)
    turn_lateral: MeanStd = (0.0, 0.0)
    turn_yaw: MeanStd = (0.0, 0.0)


@dataclass(frozen=True)
class DepthNoise:
    """A consumer stereo depth camera (RealSense D435 numbers, Redwood quantisation).

    Attributes:
        rms_per_m2: RMS depth error per squared metre of range (0 = exact).
        quant_per_m2: Quantisation step per squared metre (disparity steps).
        min_range_m: Nearer reads 0.
        max_range_m: Farther reads 0 (``inf``: the renderer's own range).
        baseline_m: Stereo baseline; the left edge has no depth for ``B * f / z`` pixels.
        edge_jump_m: A step to a neighbour larger than this times the range is an edge.
        edge_dropout_p: An edge pixel reads 0 with this probability.
        dark_luma: RGB luma (0-255) below which a surface is dark.
        dark_dropout_p: A dark pixel reads 0 with this probability.
        missing_p: Any pixel reads 0 with this probability.
    """

    rms_per_m2: float = 0.0
    quant_per_m2: float = 0.0
    min_range_m: float = 0.0
    max_range_m: float = math.inf
    baseline_m: float = 0.0
    edge_jump_m: float = 0.15
    edge_dropout_p: float = 0.0
    dark_luma: float = 0.0
    dark_dropout_p: float = 0.0
    missing_p: float = 0.0


@dataclass(frozen=True)
class RgbNoise:
    """Image noise: habitat's Gaussian model and a slowly drifting exposure.

    Attributes:
        sigma: Per-channel Gaussian noise in grey levels.
        exposure_step: Per-frame standard deviation of the log-gain random walk.
        exposure_range: Bounds of the gain.
    """

    sigma: float = 0.0
    exposure_step: float = 0.0
    exposure_range: tuple[float, float] = (1.0, 1.0)


@dataclass(frozen=True)
class OdometryNoise:
    """Odometry drift (the alphas of Probabilistic Robotics' odometry model) and its fixes.

    Attributes:
        alpha1: Rotation variance per squared radian of rotation.
        alpha2: Rotation variance per squared metre of translation.
        alpha3: Translation variance per squared metre of translation.
        alpha4: Translation variance per squared radian of rotation.
        fix_sigma_m: Residual position error after a re-localisation at a door.
        fix_sigma_deg: Residual heading error after it.
    """

    alpha1: float = 0.0
    alpha2: float = 0.0
    alpha3: float = 0.0
    alpha4: float = 0.0
    fix_sigma_m: float = 0.0
    fix_sigma_deg: float = 0.0

    @property
    def drifts(self) -> bool:
        """Whether the estimate ever departs from the truth."""
        return any(getattr(self, f"alpha{i}") > 0.0 for i in range(1, 5))


@dataclass(frozen=True)
class WorldEvents:
    """What happens in the world besides the robot.

    Attributes:
        walking_people: People walking from door to door (stopping in doorways).
        walk_speed_m_s: Their speed.
        step_seconds: Simulated time per robot action.
        doorway_pause_steps: How long a walker stands in a doorway.
        clutter_p: Per episode, the chance of a passable box beside a door on the route.
        late_door_p: Per closed-door episode, the chance that the door closes only after the
            plan is made (when the robot sets off) instead of before.
    """

    walking_people: int = 0
    walk_speed_m_s: float = 0.8
    step_seconds: float = 0.4
    doorway_pause_steps: int = 8
    clutter_p: float = 0.0
    late_door_p: float = 0.0


@dataclass(frozen=True)
class Profile:
    """One world profile.

    Attributes:
        name: Its name.
        description: For reports.
        actuation: Motion error per action.
        depth: Depth camera errors.
        rgb: Image noise.
        odometry: Pose estimate drift.
        world: People, clutter, doors.
        scale: The noise multiple this profile was scaled by (:meth:`scaled`).
    """

    name: str
    description: str = ""
    actuation: ActuationNoise = field(default_factory=ActuationNoise)
    depth: DepthNoise = field(default_factory=DepthNoise)
    rgb: RgbNoise = field(default_factory=RgbNoise)
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    world: WorldEvents = field(default_factory=WorldEvents)
    scale: float = 1.0

    @property
    def is_ideal(self) -> bool:
        """True when nothing departs from the ideal world."""
        return self == Profile(self.name, self.description, scale=self.scale)

    @property
    def label(self) -> str:
        """``name`` or ``name x0.5`` for a scaled profile."""
        return self.name if self.scale == 1.0 else f"{self.name} x{self.scale:g}"

    def scaled(self, k: float) -> Profile:
        """The profile with every noise magnitude times ``k`` (the noise sweep).

        Standard deviations, means, dropout rates and alphas (variances, so times ``k**2``)
        scale; ranges, thresholds and the world's events do not, apart from the walkers'
        count (rounded) and the clutter and late-door chances (capped at 1).

        Raises:
            UserError: ``k`` is negative.
        """
        if k < 0.0:
            raise UserError(f"a noise scale must be >= 0, got {k}")
        a = self.actuation
        d = self.depth
        o = self.odometry
        w = self.world

        def p(v: float) -> float:
            return min(1.0, v * k)

        return replace(
            self,
            actuation=replace(a, multiplier=a.multiplier * k),
            depth=replace(
                d,
                rms_per_m2=d.rms_per_m2 * k,
                quant_per_m2=d.quant_per_m2 * k,
                edge_dropout_p=p(d.edge_dropout_p),
                dark_dropout_p=p(d.dark_dropout_p),
                missing_p=p(d.missing_p),
                baseline_m=d.baseline_m * k,
            ),  # fmt: skip
            rgb=replace(
                self.rgb, sigma=self.rgb.sigma * k, exposure_step=self.rgb.exposure_step * k
            ),  # fmt: skip
            odometry=replace(
                o,
                alpha1=o.alpha1 * k * k,
                alpha2=o.alpha2 * k * k,
                alpha3=o.alpha3 * k * k,
                alpha4=o.alpha4 * k * k,
                fix_sigma_m=o.fix_sigma_m * k,
                fix_sigma_deg=o.fix_sigma_deg * k,
            ),  # fmt: skip
            world=replace(
                w,
                walking_people=round(w.walking_people * k),
                clutter_p=p(w.clutter_p),
                late_door_p=p(w.late_door_p),
            ),  # fmt: skip
            scale=self.scale * k,
        )


_SECTIONS: dict[str, type] = {
    "actuation": ActuationNoise, "depth": DepthNoise, "rgb": RgbNoise,
    "odometry": OdometryNoise, "world": WorldEvents,
}  # fmt: skip


def _section(cls: type, raw: Any, where: str) -> Any:
    if not isinstance(raw, dict):
        raise UserError(f"{where}: expected a table")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(known)}")
    values: dict[str, Any] = {}
    for k, v in raw.items():
        values[k] = tuple(float(x) for x in v) if isinstance(v, list) else v
    return cls(**values)


def profile_from_table(name: str, table: dict[str, Any], where: str = "profile") -> Profile:
    """A profile from its TOML table (sections ``actuation``, ``depth``, ``rgb`` ...).

    Raises:
        UserError: An unknown section or key (the message names it).
    """
    parts: dict[str, Any] = {}
    for key, raw in table.items():
        if key == "description":
            parts["description"] = " ".join(str(raw).split())
        elif key in _SECTIONS:
            parts[key] = _section(_SECTIONS[key], raw, f"{where} [{name}.{key}]")
        else:
            raise UserError(
                f"{where} [{name}]: unknown section {key!r}; known: "
                f"description, {', '.join(_SECTIONS)}"
            )
    return Profile(name, **parts)


@lru_cache(maxsize=1)
def _packaged() -> dict[str, Profile]:
    from haltnav_agent.resources import packaged_toml

    data = packaged_toml("haltnav_agent.executor.sim", "profiles.toml")
    return {n: profile_from_table(n, t, "profiles.toml") for n, t in data.items()}


def get_profile(name: str | Profile, scale: float = 1.0) -> Profile:
    """A packaged profile by name (``ideal``, ``realistic``, ``harsh``), scaled by ``scale``.

    Raises:
        UserError: An unknown name.
    """
    if isinstance(name, Profile):
        prof = name
    else:
        found = _packaged().get(name)
        if found is None:
            raise UserError(f"unknown profile {name!r}; choose from {', '.join(_packaged())}")
        prof = found
    return prof if scale == 1.0 else prof.scaled(scale)


# ---- the noise models ------------------------------------------------------------------------


@dataclass(frozen=True)
class MotionSample:
    """What one action really does, in the robot's frame before it.

    Attributes:
        along: Metres along the heading.
        lateral: Metres to the left.
        yaw: Radians turned after the translation.
    """

    along: float
    lateral: float
    yaw: float


def _trunc(rng: np.random.Generator, ms: MeanStd, mult: float, low: float = -math.inf) -> float:
    mean, std = ms[0] * mult, ms[1] * mult
    if std <= 0.0:
        return max(mean, low)
    v = float(np.clip(rng.normal(mean, std), mean - 3.0 * std, mean + 3.0 * std))
    return max(v, low)


def sample_motion(
    noise: ActuationNoise, forward_m: float, turn_rad: float, rng: np.random.Generator
) -> MotionSample:
    """The true motion of a commanded forward step (``turn_rad`` 0) or turn (``forward_m`` 0).

    Follows habitat-sim's noisy LoCoBot controls: one sample per action, sign-matched to the
    command, the along-track (or yaw) error bounded below by -0.95 of the command.
    """
    k = noise.multiplier
    if forward_m != 0.0:
        sign = 1.0 if forward_m > 0 else -1.0
        along = _trunc(rng, noise.forward_along, k, low=-0.95 * abs(forward_m))
        lat = _trunc(rng, noise.forward_lateral, k)
        yaw = _trunc(rng, noise.forward_yaw, k)
        return MotionSample(sign * (abs(forward_m) + along), sign * lat, sign * yaw)
    sign = 1.0 if turn_rad + 1e-8 > 0 else -1.0
    along = _trunc(rng, noise.turn_along, k)
    lat = _trunc(rng, noise.turn_lateral, k)
    yaw = _trunc(rng, noise.turn_yaw, k, low=-0.95 * abs(turn_rad))
    return MotionSample(sign * along, sign * lat, sign * (abs(turn_rad) + yaw))


def odometry_increment(
    noise: OdometryNoise,
    dx: float,
    dy: float,
    dyaw: float,
    yaw0: float,
    rng: np.random.Generator,
) -> tuple[float, float, float]:
    """What the odometry reports for a true map-frame motion ``(dx, dy, dyaw)`` from ``yaw0``.

    The alphas mean what they mean in Probabilistic Robotics' odometry model: rotation error
    from rotation (``alpha1``) and from translation (``alpha2``), translation error from
    translation (``alpha3``) and from rotation (``alpha4``), all as variances. Unlike that
    model's rotate-translate-rotate split, the errors are added in the robot's frame (along,
    across, yaw): the split is ill-conditioned for the small sideways slip of habitat's turn
    actions, which it reads as a quarter turn, a slip and a quarter turn back.
    """
    c, s = math.cos(yaw0), math.sin(yaw0)
    along, lat = c * dx + s * dy, -s * dx + c * dy
    trans = math.hypot(along, lat)
    a1, a2, a3, a4 = noise.alpha1, noise.alpha2, noise.alpha3, noise.alpha4
    sig_t = math.sqrt(a3 * trans * trans + a4 * dyaw * dyaw)
    sig_r = math.sqrt(a1 * dyaw * dyaw + a2 * trans * trans)
    along += float(rng.normal(0.0, sig_t)) if sig_t > 0 else 0.0
    lat += float(rng.normal(0.0, sig_t)) if sig_t > 0 else 0.0
    yaw = dyaw + (float(rng.normal(0.0, sig_r)) if sig_r > 0 else 0.0)
    return c * along - s * lat, s * along + c * lat, yaw


def noisy_depth(
    depth: npt.NDArray[np.float32],
    rgb: npt.NDArray[np.uint8] | None,
    noise: DepthNoise,
    focal_px: float,
    rng: np.random.Generator,
) -> npt.NDArray[np.float32]:
    """A z-depth image as a consumer stereo camera reports it (0 = no reading).

    Range-dependent Gaussian error and quantisation (both quadratic in range), a range window,
    the invalid band at the left edge (``B * f / z`` pixels), and dropouts at depth edges, on
    dark surfaces and at random (their rates add up where they meet).
    """
    f32 = np.float32
    z = np.asarray(depth, dtype=f32)
    out = z.copy()
    z2 = z * z
    if noise.rms_per_m2 > 0.0:
        out += rng.standard_normal(z.shape, dtype=f32) * f32(noise.rms_per_m2) * z2
    if noise.quant_per_m2 > 0.0:
        step = np.maximum(f32(noise.quant_per_m2) * out * out, f32(1e-4))
        out = np.round(out / step) * step
    drop = (z <= 0.0) | (out < noise.min_range_m) | (out > noise.max_range_m)
    if noise.baseline_m > 0.0:
        band = f32(noise.baseline_m * focal_px) / np.maximum(z, f32(1e-3))
        drop |= np.arange(z.shape[1], dtype=f32)[None, :] < band
    # One uniform draw per pixel against its dropout rate (edge, dark and random, added).
    rate = np.zeros(z.shape, f32)
    if noise.edge_dropout_p > 0.0:
        jump = np.zeros(z.shape, bool)
        tol = f32(noise.edge_jump_m) * np.maximum(z, f32(1.0))
        jx = np.abs(np.diff(z, axis=1)) > tol[:, 1:]
        jy = np.abs(np.diff(z, axis=0)) > tol[1:, :]
        jump[:, 1:] |= jx
        jump[:, :-1] |= jx
        jump[1:, :] |= jy
        jump[:-1, :] |= jy
        rate += jump * f32(noise.edge_dropout_p)
    if noise.dark_dropout_p > 0.0 and rgb is not None:
        luma = rgb[..., :3] @ np.array([0.299, 0.587, 0.114], f32)
        rate += (luma < noise.dark_luma) * f32(noise.dark_dropout_p)
    rate += f32(noise.missing_p)
    if noise.edge_dropout_p > 0.0 or noise.dark_dropout_p > 0.0 or noise.missing_p > 0.0:
        drop |= rng.random(z.shape, dtype=f32) < rate
    out[drop] = 0.0
    np.maximum(out, 0.0, out=out)
    return out


def noisy_rgb(
    rgb: npt.NDArray[np.uint8], noise: RgbNoise, gain: float, rng: np.random.Generator
) -> npt.NDArray[np.uint8]:
    """An RGB image under exposure ``gain`` with Gaussian noise of ``noise.sigma`` grey levels."""
    img = rgb.astype(np.float32)
    img *= np.float32(gain)
    if noise.sigma > 0.0:
        img += rng.standard_normal(img.shape, dtype=np.float32) * np.float32(noise.sigma)
    img += np.float32(0.5)  # rounds on the cast below
    np.clip(img, 0.0, 255.0, out=img)
    return img.astype(np.uint8)
