"""The OpenCV compositor, RGB-D file io and the diffusers backend's guards."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from synth_support import corridor

from haltnav_agent.errors import DependencyMissing, UserError
from haltnav_agent.protocols import Inpainter
from haltnav_agent.synth.diffusion import DiffusionInpainter, check_model_dir
from haltnav_agent.synth.imageio import read_depth, read_rgb, write_depth_png, write_rgb
from haltnav_agent.synth.perturb import CameraModel, CvCompositor
from haltnav_agent.synth.sprites import SPRITE_KINDS


def _gradient(h: int = 120, w: int = 160) -> np.ndarray:
    """A non-simulator image: a smooth colour gradient with no floor structure at all."""
    yy, xx = np.mgrid[0:h, 0:w]
    return np.stack([xx * 255 // w, yy * 255 // h, 255 - xx * 255 // w], -1).astype(np.uint8)


def test_compositor_is_an_inpainter() -> None:
    assert isinstance(CvCompositor(), Inpainter)


@pytest.mark.parametrize("kind", SPRITE_KINDS)
def test_each_kind_changes_its_mask_and_brings_depth_closer(kind: str) -> None:
    rgb, depth = corridor(3)
    res = CvCompositor(seed=1).inpaint(rgb, depth, kind=kind)
    assert res.status == "edited" and res.kind == kind and res.depth_source == "depth"
    assert res.mask.sum() > 20
    diff = np.abs(res.rgb.astype(int) - rgb.astype(int)).sum(-1)
    assert diff[res.mask].mean() > 15
    # Far from the obstacle (top corners) nothing changed.
    assert diff[:10, :10].max() == 0 and diff[:10, -10:].max() == 0
    assert res.depth is not None
    assert np.all(res.depth[res.mask] <= depth[res.mask] + 1e-6)
    assert (depth[res.mask] - res.depth[res.mask]).mean() > 0.2
    assert np.array_equal(res.depth[~res.mask], depth[~res.mask])
    # The obstacle stands in the floor region ahead: its base is below the horizon, mid-image.
    rows, cols = np.nonzero(res.mask)
    assert rows.max() > rgb.shape[0] / 2
    assert rgb.shape[1] * 0.2 < np.median(cols) < rgb.shape[1] * 0.8


def test_spots_with_a_near_wall_are_not_taken_for_floor() -> None:
    rgb, depth = corridor(0)
    walled = depth.copy()
    walled[:, rgb.shape[1] // 2 :] = 0.4  # something close fills the right half
    lefts = 0
    for seed in range(10):
        res = CvCompositor(seed=seed).inpaint(rgb, walled, kind="box")
        lefts += int(np.median(np.nonzero(res.mask)[1]) < rgb.shape[1] // 2)
    assert lefts >= 9


def test_nearer_obstacles_are_drawn_larger() -> None:
    rgb, depth = corridor(0)
    near, far = depth.copy(), depth.copy()
    near[depth > 0] = 1.0
    far[depth > 0] = 4.0
    a = CvCompositor(seed=5).inpaint(rgb, near, kind="box")
    b = CvCompositor(seed=5).inpaint(rgb, far, kind="box")
    assert a.mask.sum() > 4 * b.mask.sum()


def test_works_on_a_gradient_without_depth() -> None:
    img = _gradient()
    res = CvCompositor(seed=2, camera=CameraModel(hfov_deg=60)).inpaint(img, None, None)
    assert res.status == "edited" and res.depth is None and res.depth_source == "horizon"
    assert res.distance_m is not None and 0.6 <= res.distance_m <= 6.0
    diff = np.abs(res.rgb.astype(int) - img.astype(int)).sum(-1)
    assert diff[res.mask].mean() > 10


def test_mask_restricts_where_the_obstacle_stands() -> None:
    rgb, depth = corridor(1)
    region = np.zeros(rgb.shape[:2], bool)
    region[70:85, 10:40] = True
    res = CvCompositor(seed=0).inpaint(rgb, depth, region, kind="wet_floor_sign")
    cols = np.nonzero(res.mask)[1]
    assert 5 <= np.median(cols) <= 45


def test_lighting_follows_the_scene() -> None:
    rgb, depth = corridor(2)
    dark = (rgb * 0.3).astype(np.uint8)
    a = CvCompositor(seed=9).inpaint(rgb, depth, kind="box")
    b = CvCompositor(seed=9).inpaint(dark, depth, kind="box")
    assert b.rgb[b.mask].mean() < 0.7 * a.rgb[a.mask].mean()


def test_same_seed_same_edit() -> None:
    rgb, depth = corridor(4)
    a = CvCompositor(seed=3).inpaint(rgb, depth)
    b = CvCompositor(seed=3).inpaint(rgb, depth)
    assert a.kind == b.kind and np.array_equal(a.rgb, b.rgb)


def test_bad_inputs_are_named() -> None:
    comp = CvCompositor()
    rgb, depth = corridor(0)
    with pytest.raises(UserError, match="depth shape"):
        comp.inpaint(rgb, depth[:-1])
    with pytest.raises(UserError, match="uint8"):
        comp.inpaint(rgb.astype(np.float32), None)  # type: ignore[arg-type]
    with pytest.raises(UserError, match="mask is empty"):
        comp.inpaint(rgb, None, np.zeros(rgb.shape[:2], bool))
    with pytest.raises(UserError, match="unknown obstacle kinds"):
        CvCompositor(kinds=("piano",))


def test_rgbd_files_round_trip(tmp_path: Path) -> None:
    rgb, depth = corridor(0)
    write_rgb(tmp_path / "a.png", rgb)
    write_rgb(tmp_path / "a.jpg", rgb)
    write_depth_png(tmp_path / "d.png", depth)
    np.save(tmp_path / "d.npy", depth)
    np.save(tmp_path / "mm.npy", (depth * 1000).astype(np.uint16))
    assert np.array_equal(read_rgb(tmp_path / "a.png"), rgb)
    assert read_rgb(tmp_path / "a.jpg").shape == rgb.shape
    for name in ("d.png", "d.npy", "mm.npy"):
        assert np.allclose(read_depth(tmp_path / name), depth, atol=1.5e-3), name
    cv2.imwrite(str(tmp_path / "grey.png"), rgb[:, :, 0])
    assert read_rgb(tmp_path / "grey.png").shape == rgb.shape
    cv2.imwrite(str(tmp_path / "d8.png"), rgb[:, :, 0])
    with pytest.raises(UserError, match="16-bit"):
        read_depth(tmp_path / "d8.png")
    (tmp_path / "junk.png").write_text("not an image")
    with pytest.raises(UserError, match="junk.png"):
        read_rgb(tmp_path / "junk.png")
    with pytest.raises(UserError, match="does not exist"):
        read_depth(tmp_path / "nope.npy")


def test_diffusion_path_check_is_clear(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="does not exist.*nothing is downloaded"):
        DiffusionInpainter(tmp_path / "missing")
    (tmp_path / "file.bin").write_text("x")
    with pytest.raises(UserError, match="is a file"):
        DiffusionInpainter(tmp_path / "file.bin")
    with pytest.raises(UserError, match="model_index.json"):
        check_model_dir(tmp_path)


def test_diffusion_import_guard_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "model_index.json").write_text(json.dumps({"_class_name": "X"}))
    inp = DiffusionInpainter(tmp_path, size=64)
    assert isinstance(inp, Inpainter)
    mask = inp.default_mask(*corridor(0), kind="box")
    assert mask.any() and mask[: mask.shape[0] // 3].sum() == 0
    monkeypatch.setitem(sys.modules, "diffusers", None)  # makes `import diffusers` fail
    with pytest.raises(DependencyMissing, match=r"haltnav-agent\[diffusion\]"):
        inp.inpaint(*corridor(0))


def test_synth_modules_import_nothing_heavy() -> None:
    import subprocess

    code = (
        "import sys\n"
        "import haltnav_agent.commands.synth, haltnav_agent.synth.pipeline\n"
        "import haltnav_agent.synth.head, haltnav_agent.synth.lora, haltnav_agent.synth.diffusion\n"
        "heavy = ('torch', 'transformers', 'peft', 'diffusers')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_an_image_too_small_for_the_obstacle_comes_back_unchanged_as_copies() -> None:
    rgb = np.full((12, 12, 3), 100, np.uint8)
    depth = np.full((12, 12), 2.0, np.float32)
    res = CvCompositor(seed=1).inpaint(rgb, depth, kind="box")
    assert (res.status, res.message) == ("unchanged", "obstacle falls outside the image")
    assert res.kind == "box" and res.mask.shape == (12, 12) and not res.mask.any()
    assert res.rgb is not rgb and np.array_equal(res.rgb, rgb)
    assert res.depth is not None and res.depth is not depth and np.array_equal(res.depth, depth)
    assert CvCompositor(seed=1).inpaint(rgb, None, kind="box").depth is None
