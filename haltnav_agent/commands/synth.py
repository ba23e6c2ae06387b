"""CLI commands: ``haltnav synth physics|perturb``, ``haltnav train lora|head|eval-head|tiny-vlm``.

Thin wrappers over :mod:`haltnav_agent.synth`; every command shows a click progress bar.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from haltnav_agent.commands.choices import RegistryChoice
from haltnav_agent.commands.common import fail
from haltnav_agent.errors import HaltnavError
from haltnav_agent.registry import INPAINTERS


def register(cli: click.Group) -> None:
    """Add the ``synth`` and ``train`` groups to the haltnav group."""
    cli.add_command(synth)
    cli.add_command(train)


def _bar(total: int, label: str) -> Any:
    # Progress goes to stderr so stdout keeps only the result line (and --json output).
    return click.progressbar(length=total, label=label, show_pos=True, file=sys.stderr)


def _updater(bar: Any) -> Callable[[int], None]:
    done = [0]

    def update(n: int) -> None:
        bar.update(n - done[0])
        done[0] = n

    return update


@click.group()
def synth() -> None:
    """Synthesize halting training data (failure injection)."""


@synth.command("physics")
@click.option(
    "--map",
    "maps",
    multiple=True,
    help="osmAG map file or bundled map name (repeat; default: all bundled).",
)
@click.option("--frames", default=2000, show_default=True, help="Frames to produce.")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Dataset folder.")
@click.option("--seed", default=0, show_default=True, help="Seed of routes, placements and splits.")
@click.option(
    "--kinds", default="door,box,people,wet_floor_sign", show_default=True, help="Obstacle kinds."
)
@click.option("--overwrite", is_flag=True, help="Replace a dataset already in --out.")
def physics_cmd(
    maps: tuple[str, ...], frames: int, out: str, seed: int, kinds: str, overwrite: bool
) -> None:
    """Inject obstacles at bottleneck passages in the simulator and record labelled frames."""
    from haltnav_agent.resources import bundled_maps
    from haltnav_agent.synth.physics import PhysicsConfig
    from haltnav_agent.synth.pipeline import build_physics_dataset

    refs = list(maps) or [p.stem for p in bundled_maps()]
    cfg = PhysicsConfig(
        frames=frames, seed=seed, kinds=tuple(k.strip() for k in kinds.split(",") if k.strip())
    )
    try:
        with _bar(frames, "frames") as bar:
            run = build_physics_dataset(refs, out, cfg, overwrite=overwrite, on_frame=_updater(bar))
    except HaltnavError as exc:
        fail(exc)
    ds = run.dataset
    click.echo(
        f"{run.status}: {ds.total} frames ({run.physics.labels.get('halt', 0)} halt) from "
        f"{sum(run.physics.approaches.values())} bottleneck approaches on {len(refs)} map(s) "
        f"in {run.seconds:.1f} s -> {ds.root} (train {ds.frames['train']}, val "
        f"{ds.frames['val']}, test {ds.frames['test']}; card in CARD.md)"
    )


@synth.command("perturb")
@click.argument("images", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Dataset folder.")
@click.option(
    "--depth",
    "depths",
    multiple=True,
    type=click.Path(exists=True, dir_okay=False),
    help="Depth for each image, in order (16-bit PNG in mm or .npy); repeat.",
)
@click.option("--backend", type=RegistryChoice(INPAINTERS), default="opencv", show_default=True)
@click.option(
    "--model", default=None, help="Local diffusers pipeline folder (--backend diffusion)."
)
@click.option("--per-image", default=1, show_default=True, help="Obstructed edits per image.")
@click.option(
    "--hfov", default=79.0, show_default=True, help="Camera horizontal field of view (deg)."
)
@click.option("--seed", default=0, show_default=True)
@click.option("--overwrite", is_flag=True, help="Replace a dataset already in --out.")
def perturb_cmd(
    images: tuple[str, ...],
    out: str,
    depths: tuple[str, ...],
    backend: str,
    model: str | None,
    per_image: int,
    hfov: float,
    seed: int,
    overwrite: bool,
) -> None:
    """Edit traversable IMAGES into obstructed ones (clear/obstructed pairs as a dataset)."""
    from haltnav_agent.synth.perturb import CameraModel
    from haltnav_agent.synth.pipeline import build_perturb_dataset

    try:
        cls = INPAINTERS.load(backend)
        if backend == "diffusion":
            if model is None:
                raise click.UsageError(
                    "--backend diffusion needs --model PATH (a local pipeline folder)"
                )
            inpainter = cls(model, seed=seed, camera=CameraModel(hfov_deg=hfov))
        else:
            inpainter = cls(seed=seed, camera=CameraModel(hfov_deg=hfov))
        with _bar(len(images), "images") as bar:
            run = build_perturb_dataset(
                images,
                out,
                inpainter,
                depths=list(depths) or None,
                per_image=per_image,
                hfov_deg=hfov,
                overwrite=overwrite,
                seed=seed,
                on_image=_updater(bar),
            )
    except HaltnavError as exc:
        fail(exc)
    click.echo(
        f"{run.status}: {run.edited} edits of {len(images)} image(s) ({run.unchanged} placed "
        f"nothing), {run.dataset.total} frames in {run.seconds:.1f} s -> {run.dataset.root}"
    )


@click.group()
def train() -> None:
    """Fine-tune halting models on a synthesized dataset."""


@train.command("lora")
@click.option(
    "--data", required=True, type=click.Path(exists=True, file_okay=False), help="Dataset folder."
)
@click.option(
    "--model",
    required=True,
    type=click.Path(exists=True, file_okay=False),
    help="Local vision-language model folder (never downloaded).",
)
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Adapter folder.")
@click.option("--steps", default=200, show_default=True)
@click.option("--batch-size", default=2, show_default=True)
@click.option("--lr", default=2e-4, show_default=True)
@click.option("--rank", default=8, show_default=True, help="LoRA rank.")
@click.option("--seed", default=0, show_default=True)
def lora_cmd(
    data: str, model: str, out: str, steps: int, batch_size: int, lr: float, rank: int, seed: int
) -> None:
    """LoRA SFT of a VLM halting model (loss: NLL of the halt/continue answer)."""
    from haltnav_agent.synth.lora import train_lora

    try:
        with _bar(steps, "steps") as bar:
            res = train_lora(
                data,
                model,
                out,
                steps=steps,
                batch_size=batch_size,
                lr=lr,
                rank=rank,
                seed=seed,
                on_step=lambda s, _l: bar.update(1),
            )
    except HaltnavError as exc:
        fail(exc)
    click.echo(
        f"{res.status}: {res.steps} steps, answer NLL {res.losses[0]:.3f} -> {res.losses[-1]:.3f}, "
        f"{res.trainable_params} LoRA parameters, {res.seconds:.1f} s -> {res.adapter_dir}"
    )


@train.command("head")
@click.option(
    "--data", required=True, type=click.Path(exists=True, file_okay=False), help="Dataset folder."
)
@click.option(
    "--out", required=True, type=click.Path(dir_okay=False), help="Weights (.safetensors or .pt)."
)
@click.option("--epochs", default=20, show_default=True)
@click.option("--batch-size", default=64, show_default=True)
@click.option("--lr", default=2e-3, show_default=True)
@click.option("--seed", default=0, show_default=True)
def head_cmd(data: str, out: str, epochs: int, batch_size: int, lr: float, seed: int) -> None:
    """Train the small RGB-D halting head (an RVH scorer) on the train split."""
    from haltnav_agent.synth.head import train_head

    try:
        with _bar(epochs, "epochs") as bar:
            res = train_head(
                data,
                out,
                epochs=epochs,
                batch_size=batch_size,
                lr=lr,
                seed=seed,
                on_epoch=lambda e, _s: bar.update(1),
            )
    except HaltnavError as exc:
        fail(exc)
    best = res.history[res.best_epoch - 1]
    val = ""
    if "val_precision" in best:
        val = f", val precision {best['val_precision']:.3f} recall {best['val_recall']:.3f}"
    click.echo(
        f"{res.status}: {res.train_frames} train / {res.val_frames} val frames, best epoch "
        f"{res.best_epoch}/{res.epochs}{val}, {res.seconds:.1f} s -> {res.weights}"
    )


@train.command("eval-head")
@click.option(
    "--data", required=True, type=click.Path(exists=True, file_okay=False), help="Dataset folder."
)
@click.option("--weights", required=True, type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--split", type=click.Choice(["train", "val", "test"]), default="test", show_default=True
)
@click.option(
    "--threshold", default=0.5, show_default=True, help="Halt when the score is below this."
)
@click.option("--no-depth", is_flag=True, help="Withhold depth: score from RGB alone.")
@click.option("--json", "as_json", is_flag=True, help="Print the numbers as JSON.")
def eval_head_cmd(
    data: str, weights: str, split: str, threshold: float, no_depth: bool, as_json: bool
) -> None:
    """Precision/recall of the head and of the depth-geometry scorer on one split."""
    from haltnav_agent.synth.evaluate import evaluate_head, format_reports
    from haltnav_agent.synth.records import load_split

    try:
        n = len(load_split(data, split))
        with _bar(2 * n, "frames") as bar:
            ev = evaluate_head(
                data,
                weights,
                split=split,
                threshold=threshold,
                use_depth=not no_depth,
                on_frame=_updater(bar),
            )
    except HaltnavError as exc:
        fail(exc)
    if as_json:
        rows = [
            {
                "scorer": r.scorer,
                "frames": r.n,
                "precision": r.precision,
                "recall": r.recall,
                "f1": r.f1,
                "accuracy": r.accuracy,
                "tp": r.tp,
                "fp": r.fp,
                "fn": r.fn,
                "tn": r.tn,
                "ms_per_frame": r.mean_ms,
                "by_kind": {k: list(v) for k, v in r.by_kind.items()},
            }
            for r in ev.reports
        ]
        doc = {"split": ev.split, "frames": ev.frames, "depth": ev.use_depth, "reports": rows}
        click.echo(json.dumps(doc, indent=2))
    else:
        seen = "RGB-D" if ev.use_depth else "RGB only"
        click.echo(f"{ev.split} split ({ev.frames} frames, unseen scenes, {seen}):\n")
        click.echo(format_reports(ev.reports))


@train.command("tiny-vlm")
@click.option("--out", required=True, type=click.Path(file_okay=False), help="Model folder.")
@click.option("--seed", default=0, show_default=True)
def tiny_vlm_cmd(out: str, seed: int) -> None:
    """Build a tiny random-weight LLaVA locally, to try `train lora` without a real model."""
    from haltnav_agent.synth.tiny_vlm import build_tiny_vlm

    try:
        path = build_tiny_vlm(Path(out), seed=seed)
    except HaltnavError as exc:
        fail(exc)
    click.echo(f"tiny VLM (random weights, for smoke runs) -> {path}")
