"""A diffusers inpainting backend for the ``Inpainter`` protocol (extra ``[diffusion]``).

It loads a Stable-Diffusion-style inpainting pipeline from a folder the user already has
(``AutoPipelineForInpainting.from_pretrained(path, local_files_only=True)``): nothing is ever
downloaded. Where no mask is given, the mask is the footprint an obstacle of the chosen kind
would have on the floor ahead, from the same placement rule the OpenCV compositor uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BackendError, DependencyMissing, UserError
from haltnav_agent.synth.perturb import DEFAULT_CAMERA, CameraModel, check_rgbd, plan_placement
from haltnav_agent.synth.sprites import SPRITE_KINDS, SPRITE_SIZE_M
from haltnav_agent.types import PerturbResult

__all__ = ["PROMPTS", "DiffusionInpainter", "check_model_dir"]

PROMPTS: dict[str, str] = {
    "box": "a large cardboard box standing on the floor of an indoor corridor, photo",
    "cleaning_cart": "a yellow janitor cleaning cart with a mop bucket on the floor, photo",
    "wet_floor_sign": "a yellow wet floor caution sign standing on the floor, photo",
    "people": "two people standing and talking in an indoor corridor, photo",
}
NEGATIVE_PROMPT = "blurry, cartoon, drawing, distorted, empty floor"


def check_model_dir(path: str | Path) -> Path:
    """Check that ``path`` is a local diffusers pipeline folder (it holds ``model_index.json``).

    Raises:
        UserError: It does not exist, is not a folder, or is not a diffusers pipeline.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise UserError(
            f"diffusion model path {str(p)!r} does not exist; give a local folder holding a "
            "diffusers inpainting pipeline (e.g. one saved with save_pretrained); nothing is "
            "downloaded"
        )
    if not p.is_dir():
        raise UserError(f"diffusion model path {str(p)!r} is a file, not a pipeline folder")
    if not (p / "model_index.json").is_file():
        raise UserError(
            f"diffusion model path {str(p)!r} has no model_index.json, so it is not a "
            "diffusers pipeline folder"
        )
    return p


class DiffusionInpainter:
    """Inpaints an obstacle into the floor region ahead with a local diffusers pipeline.

    Args:
        model_path: A local diffusers inpainting pipeline folder.
        kinds: Obstacle kinds whose prompts a call draws from.
        device: The torch device, e.g. ``cpu`` or ``cuda``.
        steps: Denoising steps.
        guidance_scale: Classifier-free guidance.
        size: Square side the image is resized to for the pipeline (a multiple of 8).
        seed: Seed for kinds, placements and the pipeline's noise.
        camera: Camera model used to size the default mask.

    Raises:
        UserError: ``model_path`` is not a pipeline folder (checked before anything loads).
    """

    name = "diffusion"

    def __init__(
        self,
        model_path: str | Path,
        *,
        kinds: Sequence[str] = SPRITE_KINDS,
        device: str = "cpu",
        steps: int = 25,
        guidance_scale: float = 7.5,
        size: int = 512,
        seed: int = 0,
        camera: CameraModel = DEFAULT_CAMERA,
    ) -> None:
        self.model_path = check_model_dir(model_path)
        bad = [k for k in kinds if k not in PROMPTS]
        if bad or not kinds:
            raise UserError(
                f"unknown obstacle kinds {bad or '(none)'}; choose from {list(PROMPTS)}"
            )
        if size % 8:
            raise UserError(f"size must be a multiple of 8, got {size}")
        self.kinds = tuple(kinds)
        self.device = device
        self.steps = int(steps)
        self.guidance_scale = float(guidance_scale)
        self.size = int(size)
        self.seed = int(seed)
        self.camera = camera
        self._rng = np.random.default_rng(seed)
        self._pipe: Any = None

    def _pipeline(self) -> Any:
        if self._pipe is None:
            try:
                import torch  # noqa: F401
                from diffusers import AutoPipelineForInpainting
            except ImportError:
                raise DependencyMissing("diffusers", "diffusion", "Diffusion inpainting") from None
            try:
                pipe = AutoPipelineForInpainting.from_pretrained(
                    str(self.model_path), local_files_only=True
                )
            except (OSError, ValueError) as exc:
                raise BackendError(
                    f"could not load a diffusers inpainting pipeline from {self.model_path}: {exc}"
                ) from exc
            self._pipe = pipe.to(self.device)
        return self._pipe

    def default_mask(
        self, rgb: npt.NDArray[np.uint8], depth: npt.NDArray[np.float32] | None, kind: str
    ) -> npt.NDArray[np.bool_]:
        """The rectangle an obstacle of ``kind`` would cover on the floor ahead."""
        h, w = rgb.shape[:2]
        pl = plan_placement(rgb.shape, depth, None, kind, self._rng, camera=self.camera)
        x0, y0 = max(0, pl.u - pl.width_px // 2), max(0, pl.v - pl.height_px + 1)
        mask = np.zeros((h, w), bool)
        mask[y0 : min(h, pl.v + 1), x0 : min(w, x0 + pl.width_px)] = True
        return mask

    def inpaint(
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
        *,
        kind: str | None = None,
    ) -> PerturbResult:
        """Inpaint one obstacle; the returned depth is None (the pipeline does not know it).

        Raises:
            UserError: Shapes or types do not fit.
            DependencyMissing: diffusers (or torch) is not installed.
            BackendError: The pipeline does not load or fails.
        """
        check_rgbd(rgb, depth, mask)
        kind = kind or str(self._rng.choice(self.kinds))
        if kind not in SPRITE_SIZE_M:
            raise UserError(f"unknown obstacle kind {kind!r}")
        region = mask if mask is not None else self.default_mask(rgb, depth, kind)
        pipe = self._pipeline()
        import torch
        from PIL import Image

        h, w = rgb.shape[:2]
        image = Image.fromarray(rgb).resize((self.size, self.size), Image.Resampling.BICUBIC)
        mask_img = Image.fromarray(region.astype(np.uint8) * 255).resize(
            (self.size, self.size), Image.Resampling.NEAREST
        )
        gen = torch.Generator(device="cpu").manual_seed(
            self.seed + int(self._rng.integers(1 << 30))
        )
        try:
            out = pipe(
                prompt=PROMPTS[kind],
                negative_prompt=NEGATIVE_PROMPT,
                image=image,
                mask_image=mask_img,
                num_inference_steps=self.steps,
                guidance_scale=self.guidance_scale,
                generator=gen,
            ).images[0]
        except (RuntimeError, ValueError) as exc:
            raise BackendError(f"diffusion inpainting failed: {exc}") from exc
        edited = np.asarray(out.convert("RGB").resize((w, h), Image.Resampling.BICUBIC), np.uint8)
        # Keep the original pixels outside the mask: the VAE round trip softens the whole frame.
        result = np.where(region[..., None], edited, rgb).astype(np.uint8)
        return PerturbResult(
            rgb=result,
            depth=None,
            mask=region.copy(),
            kind=kind,
            status="edited",
            message=f"{kind} inpainted by {self.model_path.name}; depth unknown",
        )
