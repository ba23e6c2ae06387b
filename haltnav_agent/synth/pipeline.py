"""End-to-end synthesis runs: frames from the physics engine or from image edits, into a dataset."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

from haltnav_agent.errors import UserError
from haltnav_agent.protocols import Inpainter
from haltnav_agent.synth.dataset import DatasetSummary, DatasetWriter
from haltnav_agent.synth.imageio import read_depth, read_rgb
from haltnav_agent.synth.physics import PhysicsConfig, PhysicsSummary, run_physics
from haltnav_agent.synth.types import PlanContext, TrainingFrame

__all__ = ["PerturbRun", "PhysicsRun", "build_perturb_dataset", "build_physics_dataset"]


@dataclass(frozen=True)
class PhysicsRun:
    """A physics dataset build.

    Attributes:
        status: ``complete`` when the requested frames were made, else ``exhausted``.
        physics: What the engine did.
        dataset: What was written.
        seconds: Wall time, writing included.
    """

    status: Literal["complete", "exhausted"]
    physics: PhysicsSummary
    dataset: DatasetSummary
    seconds: float


def build_physics_dataset(
    maps: Sequence[str | Path],
    out: str | Path,
    config: PhysicsConfig = PhysicsConfig(),  # noqa: B008 - frozen, so sharing it is safe
    *,
    overwrite: bool = False,
    on_frame: Callable[[int], None] | None = None,
) -> PhysicsRun:
    """Run the physics engine over ``maps`` and write a split dataset to ``out``."""
    t0 = time.perf_counter()
    notes = {
        "generator": "haltnav synth physics",
        "maps given": ", ".join(str(m) for m in maps),
        "seed": str(config.seed),
        "distances (m)": ", ".join(f"{d:g}" for d in config.distances)
        + f" ({config.distances_per_round} per approach and round)",
        "poses": "facing the passage, and following the route's heading where that differs",
        "yaw jitter (deg)": f"+-{config.yaw_jitter_deg:g} ({config.wide_yaw_fraction:.0%} of poses "
        f"+-{config.wide_yaw_deg:g})",
        "hard negatives": f"{config.aside_fraction:.0%} of poses also get an obstacle beside the "
        "door or beyond it",
        "obstacles before the passage": f"{config.midway_fraction:.0%} of approaches also get "
        "one across the way 0.7-1.6 m before the passage",
        "label rule": f"halt when a robot of radius {config.label_radius_m:g} m can no longer "
        f"drive through the target passage keeping within {config.label_band_m:g} m of the "
        "straight way from the camera",
    }
    writer = DatasetWriter(out, seed=config.seed, overwrite=overwrite, notes=notes)

    def sink(frame: TrainingFrame) -> None:
        writer.add(frame)
        if on_frame is not None:
            on_frame(len(writer))

    summary = run_physics(maps, sink, config)
    ds = writer.finish()
    return PhysicsRun(summary.status, summary, ds, time.perf_counter() - t0)


@dataclass(frozen=True)
class PerturbRun:
    """An image-edit dataset build.

    Attributes:
        status: ``written``, or ``partial`` when some edits placed nothing.
        edited: Images that got an obstacle.
        unchanged: Images where the inpainter placed nothing (kept only as clear frames).
        dataset: What was written.
        seconds: Wall time.
    """

    status: Literal["written", "partial"]
    edited: int
    unchanged: int
    dataset: DatasetSummary
    seconds: float


def build_perturb_dataset(
    images: Sequence[str | Path],
    out: str | Path,
    inpainter: Inpainter,
    *,
    depths: Sequence[str | Path] | None = None,
    per_image: int = 1,
    hfov_deg: float = 79.0,
    overwrite: bool = False,
    seed: int = 0,
    on_image: Callable[[int], None] | None = None,
) -> PerturbRun:
    """Edit traversable images into obstructed ones and write clear/obstructed pairs to ``out``.

    Each source image is its own scene (its clear frame and its edits share a split). The
    plan context is unknown, so the prompts ask about the way straight ahead.

    Raises:
        UserError: No images, depths not matching images one to one, or unreadable files.
    """
    t0 = time.perf_counter()
    if not images:
        raise UserError("give at least one image")
    if depths is not None and len(depths) != len(images):
        raise UserError(f"{len(depths)} depth files for {len(images)} images; give one per image")
    if per_image < 1:
        raise UserError(f"per_image must be at least 1, got {per_image}")
    notes = {"generator": f"haltnav synth perturb ({inpainter.name})", "seed": str(seed)}
    writer = DatasetWriter(out, seed=seed, overwrite=overwrite, notes=notes)
    edited = unchanged = 0
    for i, path in enumerate(images):
        p = Path(path)
        rgb = read_rgb(p)
        dpath = None if depths is None else depths[i]
        depth = None if dpath is None else read_depth(dpath)
        if depth is not None and depth.shape != rgb.shape[:2]:
            raise UserError(f"depth {dpath} is {depth.shape} but image {p} is {rgb.shape[:2]}")
        stem = "".join(c for c in p.stem if c.isalnum())[:40] or "img"
        clear = TrainingFrame(
            rgb=rgb,
            depth=depth,
            label="no_halt",
            obstacle_kind="none",
            scene=f"images:{i:05d}_{stem}",
            source="perturb",
            context=PlanContext(),
            pose=None,
            hfov_deg=hfov_deg,
            frame_id=f"img{i:05d}_{stem}_clear",
            extra={"source_image": str(p)},
        )
        writer.add(clear)
        for k in range(per_image):
            res = inpainter.inpaint(rgb, depth, None)
            if res.status != "edited":
                unchanged += 1
                continue
            edited += 1
            writer.add(
                replace(
                    clear,
                    rgb=res.rgb,
                    depth=res.depth,
                    label="halt",
                    obstacle_kind=res.kind,
                    placement="blocking",
                    frame_id=f"img{i:05d}_{stem}_edit{k}",
                    extra={"source_image": str(p), "distance_m": res.distance_m},
                )
            )
        if on_image is not None:
            on_image(i + 1)
    ds = writer.finish()
    status: Literal["written", "partial"] = "partial" if unchanged else "written"
    return PerturbRun(status, edited, unchanged, ds, time.perf_counter() - t0)
