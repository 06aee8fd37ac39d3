"""``depth360-calibrate``: a video and its velocity log in, the learned lens and its exports out.

The small case runs end to end on two sequences of the tiny built-in data (16 frames at 32 px, a few
training steps): the lens does not converge in four steps, so these tests check the pipeline, the
files and the resume logic; whether the learned lens reaches the true one is the documented benchmark
(docs/lens.md, `python -m depth360.calibrate ... true_camera=...` on the ladder_equisolid preset).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml
from helpers import CONF
from hydra import compose, initialize_config_dir

from depth360.config_checks import ConfigError
from depth360.data.io import DataError

SEQUENCES = ("train_000", "train_001")


def _calibrate(overrides: list[str]) -> dict:
    from depth360.calibrate import run

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return run(compose("calibrate", overrides=overrides))


@pytest.fixture(scope="module")
def videos(sim_cache, tmp_path_factory) -> tuple[list[Path], list[Path]]:
    """Two simulator sequences as MP4 videos (5 fps, the simulator's frame time) with their logs."""
    folder = tmp_path_factory.mktemp("videos")
    inputs, logs = [], []
    for name in SEQUENCES:
        seq = sim_cache / "sim-tiny" / "gs" / name
        frames = sorted((seq / "images").glob("*.jpg"))
        video = folder / f"{name}.mp4"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (64, 32))
        for f in frames:
            writer.write(cv2.imread(str(f)))
        writer.release()
        inputs.append(video)
        logs.append(folder / f"{name}.csv")
        shutil.copyfile(seq / "velocities.csv", logs[-1])  # frame, time, v, omega
    return inputs, logs


def _args(sim_cache: Path, videos, out: Path, *extra: str) -> list[str]:
    inputs, logs = videos
    gs = sim_cache / "sim-tiny" / "gs"
    return [
        f"input=[{','.join(map(str, inputs))}]",
        f"velocities=[{','.join(map(str, logs))}]",
        f"out={out}",
        "lens_size=32",
        f"mask={gs / 'mask.png'}",
        f"true_camera={gs / 'train_000' / 'camera.json'}",
        "num_workers=0",
        "progress=false",
        "report_frames=3",
        "train_overrides=['data.lens_size=[64,64]','trainer.log_every_n_steps=1']",
        *extra,
    ]


@pytest.fixture(scope="module")
def calibrated(sim_cache, videos, module_tmp):
    out = module_tmp / "calib"
    summary = _calibrate(_args(sim_cache, videos, out, "steps=2"))
    return out, summary


def test_calibrate_imports_trains_and_exports_the_lens(calibrated, sim_cache):
    out, summary = calibrated
    # The import: one GS sequence per video, every frame inside its velocity log, the mask ANDed in.
    data = out / "data"
    assert (data / "splits" / "train.txt").read_text().split() == list(SEQUENCES)
    for name in SEQUENCES:
        assert len(list((data / name / "images").glob("*.png"))) == 8
        rows = (data / name / "velocities.csv").read_text().splitlines()
        assert rows[0] == "frame,time,v,omega" and len(rows) == 9
    gs_mask = cv2.imread(str(sim_cache / "sim-tiny" / "gs" / "mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    mask = cv2.imread(str(data / "mask.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert mask.shape == (32, 64) and not (mask & ~gs_mask).any() and mask.sum() > 0.3 * mask.size
    assert summary["frames"] == 16 and summary["plan"]["max_steps"] == 2
    # The training: a global lens (no per-image head), its last weights at the planned step.
    ckpt = torch.load(out / "train" / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    assert ckpt["global_step"] == 2
    assert any(k.startswith("camera.logits") for k in ckpt["state_dict"])
    assert ckpt["depth360_config"]["camera"]["model"] == "learned_global"
    # The exports: camera.json, OpenCV, the four Kalibr camchains with their fit errors.
    camera = json.loads((out / "camera.json").read_text())
    assert camera["camera_model"] == "axisymmetric" and camera["image_width"] == 32
    fs = cv2.FileStorage(str(out / "camera_opencv.yaml"), cv2.FILE_STORAGE_READ)
    assert fs.getNode("front_K").mat().shape == (3, 3)
    for model in ("ds", "eucm", "omni", "equidistant"):
        chain = yaml.safe_load((out / f"camchain_{model}.yaml").read_text())
        assert set(chain) == {"cam0", "cam1"} and chain["cam0"]["resolution"] == [32, 32]
        assert chain["cam0"]["max_ray_angle_error_deg"] >= 0
    # Scored against the true lens: a global lens's two steps do not move it far from its start.
    errors = summary["errors"]
    assert set(errors) == {"front", "back"}
    for err in errors.values():
        assert 5.0 < err["ray_err_median_deg"] < 10.0 and 0.0 <= err["principal_point_err"] < 0.05
    assert json.loads((out / "calibration.json").read_text())["errors"] == errors
    # The report.
    report = cv2.imread(str(out / "report.png"))
    assert report is not None and report.shape[0] > 500 and report.std() > 10
    html = (out / "report.html").read_text()
    assert "report.png" in html and "camchain_ds.yaml" in html and "median ray-angle error" in html


def test_calibrate_resumes_and_does_not_redo_finished_work(calibrated, sim_cache, videos, capsys):
    """The same out again: nothing is re-imported or retrained; more steps continue the checkpoint;
    resume=false refuses to overwrite a run."""
    out, _ = calibrated
    ckpt = out / "train" / "checkpoints" / "last.ckpt"
    stamp = ckpt.stat().st_mtime_ns
    _calibrate(_args(sim_cache, videos, out, "steps=2"))
    assert ckpt.stat().st_mtime_ns == stamp  # finished: not retrained
    assert "imported" not in capsys.readouterr().out
    with pytest.raises(ConfigError, match="resume=true continues it"):
        _calibrate(_args(sim_cache, videos, out, "steps=3", "resume=false"))
    summary = _calibrate(_args(sim_cache, videos, out, "steps=3"))
    assert "resuming from" in capsys.readouterr().out
    assert torch.load(ckpt, map_location="cpu", weights_only=False)["global_step"] == 3
    assert summary["plan"]["max_steps"] == 3
    curves = [p for p in (out / "train" / "csv").glob("version_*/metrics.csv")]
    assert len(curves) == 2  # one CSV per session; the report's curves join them


def test_schedule_is_sized_from_the_video():
    from omegaconf import OmegaConf

    from depth360.calibrate import schedule

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("calibrate", overrides=["input=x", "velocities=x", "out=x"])
    assert schedule(1500, cfg) == {
        "max_steps": 2500,
        "pose_warmup_steps": 1500,
        "camera_warmup_steps": 1800,
        "batch_size": 4,
    }  # rung d's schedule for rung d's amount of video (the ladder's 30 x 50 train frames)
    assert schedule(100, cfg)["max_steps"] == 1000 and schedule(10**6, cfg)["max_steps"] == 20000
    cfg = OmegaConf.merge(cfg, {"steps": 10})
    assert schedule(2500, cfg)["max_steps"] == 10 and schedule(2500, cfg)["camera_warmup_steps"] == 7


def test_calibrate_input_errors_name_what_is_wrong(sim_cache, videos, tmp_path):
    inputs, logs = videos
    with pytest.raises(ConfigError, match="velocities: expected one velocity log"):
        _calibrate([f"input=[{inputs[0]},{inputs[1]}]", f"velocities={logs[0]}", f"out={tmp_path / 'a'}"])
    square = tmp_path / "square.mp4"
    writer = cv2.VideoWriter(str(square), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (32, 32))
    for _ in range(3):
        writer.write(np.zeros((32, 32, 3), np.uint8))
    writer.release()
    with pytest.raises(DataError, match=r"frames are 32x32; frame_layout=side_by_side expects"):
        _calibrate([f"input={square}", f"velocities={logs[0]}", f"out={tmp_path / 'b'}"])
    with pytest.raises(ConfigError, match="frame_layout: expected one of"):
        _calibrate([f"input={inputs[0]}", f"velocities={logs[0]}", f"out={tmp_path / 'c'}", "frame_layout=x"])
    with pytest.raises(DataError, match="not a GS-style dataset"):
        _calibrate(["input=null", "velocities=null", f"dataset={tmp_path}", f"out={tmp_path / 'd'}"])
