"""``haltnav synth ...`` and ``haltnav train ...`` end to end on small inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from synth_support import corridor

from haltnav_agent.cli import cli
from haltnav_agent.synth.imageio import write_depth_png, write_rgb


@pytest.fixture(scope="module")
def physics_ds(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "ds"
    res = CliRunner().invoke(
        cli, ["synth", "physics", "--map", "home_apartment", "--frames", "60", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "complete: 60 frames" in res.output and "CARD.md" in res.output
    return out


def test_physics_writes_a_dataset(physics_ds: Path) -> None:
    for name in ("train.jsonl", "val.jsonl", "test.jsonl", "CARD.md"):
        assert (physics_ds / name).is_file()
    n = sum(
        len((physics_ds / f"{s}.jsonl").read_text().splitlines()) for s in ("train", "val", "test")
    )
    assert n == 60
    again = CliRunner().invoke(
        cli,
        ["synth", "physics", "--map", "home_apartment", "--frames", "5", "--out", str(physics_ds)],
    )
    assert again.exit_code != 0 and "already holds a dataset" in again.output


def test_an_out_that_cannot_be_written_exits_4_before_the_work(
    physics_ds: Path, tmp_path: Path
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    runs = {
        blocker / "ds": ["synth", "physics", "--map", "home_apartment", "--frames", "5"],
        blocker / "head.safetensors": ["train", "head", "--data", str(physics_ds)],
    }
    for target, args in runs.items():
        res = CliRunner().invoke(cli, [*args, "--out", str(target)])
        assert res.exit_code == 4, res.output
        assert f"cannot write {target}" in res.stderr and f"{blocker} is a file" in res.stderr
        assert "trained" not in res.output and "frames" not in res.stdout


def test_head_train_and_eval(physics_ds: Path, tmp_path: Path) -> None:
    weights = tmp_path / "head.safetensors"
    res = CliRunner().invoke(
        cli, ["train", "head", "--data", str(physics_ds), "--out", str(weights), "--epochs", "1"]
    )
    assert res.exit_code == 0, res.output
    assert "trained:" in res.output and weights.is_file()
    ev = CliRunner().invoke(
        cli, ["train", "eval-head", "--data", str(physics_ds), "--weights", str(weights), "--json"]
    )
    assert ev.exit_code == 0, ev.output
    doc = json.loads(ev.output[ev.output.index("{") :])
    assert [r["scorer"] for r in doc["reports"]] == ["halting_head", "depth"]
    assert doc["reports"][0]["frames"] == doc["frames"] > 0
    table = CliRunner().invoke(
        cli,
        ["train", "eval-head", "--data", str(physics_ds), "--weights", str(weights), "--no-depth"],
    )
    assert (
        table.exit_code == 0 and "| halting_head |" in table.output and "RGB only" in table.output
    )


def test_perturb_any_images(tmp_path: Path) -> None:
    paths, depths = [], []
    for i in range(2):
        rgb, depth = corridor(i)
        write_rgb(tmp_path / f"frame{i}.png", rgb)
        paths.append(str(tmp_path / f"frame{i}.png"))
    write_depth_png(tmp_path / "d0.png", corridor(0)[1])
    np.save(tmp_path / "d1.npy", corridor(1)[1])
    depths = [str(tmp_path / "d0.png"), str(tmp_path / "d1.npy")]
    out = tmp_path / "pert"
    args = ["synth", "perturb", *paths, "--out", str(out), "--per-image", "2"]
    for d in depths:
        args += ["--depth", d]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    assert "4 edits of 2 image(s)" in res.output
    lines = [
        json.loads(x)
        for s in ("train", "val", "test")
        for x in (out / f"{s}.jsonl").read_text().splitlines()
    ]
    assert len(lines) == 6
    assert sum(x["meta"]["label"] == "halt" for x in lines) == 4
    assert all(x["meta"]["depth"] for x in lines)
    bad = CliRunner().invoke(
        cli,
        [
            "synth",
            "perturb",
            paths[0],
            "--out",
            str(tmp_path / "x"),
            "--depth",
            depths[0],
            "--depth",
            depths[1],
        ],
    )
    assert bad.exit_code != 0 and "2 depth files for 1 images" in bad.output


def test_diffusion_backend_errors_are_clear(tmp_path: Path) -> None:
    rgb, _ = corridor(0)
    write_rgb(tmp_path / "a.png", rgb)
    res = CliRunner().invoke(
        cli,
        [
            "synth",
            "perturb",
            str(tmp_path / "a.png"),
            "--out",
            str(tmp_path / "o"),
            "--backend",
            "diffusion",
        ],
    )
    assert res.exit_code != 0 and "needs --model" in res.output
    res = CliRunner().invoke(
        cli,
        [
            "synth",
            "perturb",
            str(tmp_path / "a.png"),
            "--out",
            str(tmp_path / "o"),
            "--backend",
            "diffusion",
            "--model",
            str(tmp_path / "nope"),
        ],
    )
    assert res.exit_code != 0 and "does not exist" in res.output


def test_lora_on_a_tiny_vlm(physics_ds: Path, tmp_path: Path) -> None:
    pytest.importorskip("peft")
    model = tmp_path / "tiny"
    res = CliRunner().invoke(cli, ["train", "tiny-vlm", "--out", str(model)])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(
        cli,
        [
            "train",
            "lora",
            "--data",
            str(physics_ds),
            "--model",
            str(model),
            "--out",
            str(tmp_path / "adapter"),
            "--steps",
            "2",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "trained: 2 steps" in res.output
    assert (tmp_path / "adapter" / "adapter_config.json").is_file()
