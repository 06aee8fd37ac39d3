"""The THETA S importer: lens crops land where predicted, the mask, velocities at frame times, CLI."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers_kitti import theta_frame

from depth360.data.gs import GSSequenceDataset
from depth360.data.import_theta import ThetaImportConfig, import_theta
from depth360.data.io import DataError

REPO = Path(__file__).resolve().parents[1]


def write_log(path, times, v=None, omega=None):
    times = np.asarray(times, dtype=float)
    v = 2.0 * times if v is None else v
    omega = -times if omega is None else omega
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "v", "omega"])
        w.writerows(
            zip(
                times.tolist(),
                np.broadcast_to(v, times.shape).tolist(),
                np.broadcast_to(omega, times.shape).tolist(),
            )
        )
    return path


def write_frames(folder, frames):
    folder.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{i}.png"), f)
    return folder


def spot_centroid(image, background):
    """Sub-pixel centroid of where ``image`` is brighter than ``background`` (both BGR uint8)."""
    diff = np.clip(image.astype(np.float64) - background.astype(np.float64), 0, None).sum(-1)
    yy, xx = np.mgrid[0 : diff.shape[0], 0 : diff.shape[1]]
    return float((diff * xx).sum() / diff.sum()), float((diff * yy).sum() / diff.sum())


def expected_spot(x, y, centre, flip_columns):
    """The importer's geometry, written out: 560x560 square whose pixel (280, 280) is the circle
    centre, transposed (rows <-> columns), then mirrored left-right (front) or upside down (back),
    area-resized to 128 (pixel centres: (i + 0.5) * 128 / 560 - 0.5)."""
    col, row = x - (centre[0] - 280), y - (centre[1] - 280)
    col, row = row, col  # transpose
    if flip_columns:
        col = 559 - col
    else:
        row = 559 - row
    s = 128 / 560
    return (col + 0.5) * s - 0.5, (row + 0.5) * s - 0.5


def test_patterns_land_at_the_predicted_spot(tmp_path):
    plain = theta_frame()
    marked = plain.copy()
    front, back = (200, 250), (1050, 400)  # raw pixels inside the front and back circles
    cv2.rectangle(marked, (front[0] - 4, front[1] - 4), (front[0] + 4, front[1] + 4), (255, 255, 255), -1)
    cv2.rectangle(marked, (back[0] - 4, back[1] - 4), (back[0] + 4, back[1] + 4), (255, 255, 255), -1)
    frames = write_frames(tmp_path / "raw", [plain, marked, plain])
    cfg = ThetaImportConfig(
        input=str(frames),
        velocities=str(write_log(tmp_path / "v.csv", np.arange(0.0, 1.01, 0.1))),
        out=str(tmp_path / "gs"),
        fps=10.0,
        progress=False,
    )
    report = import_theta(cfg)
    assert report.sequences == {"raw": 3}
    images = tmp_path / "gs" / "raw" / "images"
    out, ref = cv2.imread(str(images / "000001.png")), cv2.imread(str(images / "000000.png"))
    assert out.shape == (128, 256, 3)
    got_front = spot_centroid(out[:, :128], ref[:, :128])
    got_back = spot_centroid(out[:, 128:], ref[:, 128:])
    assert got_front == pytest.approx(expected_spot(*front, (310, 321), True), abs=1.0)
    assert got_back == pytest.approx(expected_spot(*back, (971, 321), False), abs=1.0)
    # The lens interiors keep their colours: front bluish (B = 90), back reddish (R = 90) in BGR.
    assert ref[64, 64].tolist() == [90, 60, 40] and ref[64, 192].tolist() == [40, 60, 90]


def test_mask_is_inside_both_circles(tmp_path):
    frames = write_frames(tmp_path / "raw", [theta_frame(), theta_frame()])
    cfg = ThetaImportConfig(
        input=str(frames),
        velocities=str(write_log(tmp_path / "v.csv", np.arange(0.0, 1.01, 0.1))),
        out=str(tmp_path / "gs"),
        fps=10.0,
        progress=False,
    )
    import_theta(cfg)
    mask = cv2.imread(str(tmp_path / "gs" / "mask.png"), cv2.IMREAD_GRAYSCALE) > 127
    assert mask.shape == (128, 256)
    for lens in (mask[:, :128], mask[:, 128:]):
        yy, xx = np.mgrid[0:128, 0:128]
        r = np.hypot(xx - 63.5, yy - 63.5)
        assert lens[r < 60].all() and not lens[r > 64.5].any()  # the image circle, pixel-exact to ~1 px
        assert lens.mean() == pytest.approx(np.pi / 4, abs=0.03)
    # The mask agrees with the images: masked pixels show the circle's colour, far outside is black.
    front = cv2.imread(str(tmp_path / "gs" / "raw" / "images" / "000000.png"))[:, :128]
    assert (front[mask[:, :128]] == [90, 60, 40]).all() and (front[r > 65.5] == 0).all()


def test_velocities_at_frame_times_drops_and_gaps(tmp_path):
    frames = write_frames(tmp_path / "raw", [theta_frame(i) for i in range(12)])
    times = tmp_path / "times.txt"
    times.write_text("".join(f"{0.1 * i:.3f}\n" for i in range(12)))
    log = write_log(tmp_path / "v.csv", [0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.7, 0.75, 0.8, 0.85])
    cfg = ThetaImportConfig(
        input=str(frames),
        velocities=str(log),
        out=str(tmp_path / "gs"),
        times=str(times),
        max_gap=0.15,
        name="run",
        progress=False,
    )
    report = import_theta(cfg)
    assert (report.frames_read, report.dropped_before, report.dropped_after, report.dropped_in_gaps) == (
        12,
        3,
        3,
        1,
    )
    assert report.sequences == {"run_000": 3, "run_001": 2}  # the gap 0.5-0.7 s splits the run
    rows = list(csv.DictReader((tmp_path / "gs" / "run_000" / "velocities.csv").open()))
    assert [int(r["frame"]) for r in rows] == [0, 1, 2]
    np.testing.assert_allclose([float(r["time"]) for r in rows], [0.3, 0.4, 0.5], atol=1e-6)
    np.testing.assert_allclose([float(r["v"]) for r in rows], [0.6, 0.8, 1.0], atol=1e-6)  # v = 2 t
    np.testing.assert_allclose([float(r["omega"]) for r in rows], [-0.3, -0.4, -0.5], atol=1e-6)
    assert (tmp_path / "gs" / "splits" / "train.txt").read_text() == "run_000\nrun_001\n"
    assert sorted(p.name for p in (tmp_path / "gs" / "run_001" / "images").iterdir()) == [
        "000000.png",
        "000001.png",
    ]
    # The existing GS reader takes the result (velocities, mask, splits).
    ds = GSSequenceDataset(tmp_path / "gs", "train", mode="train", n_g=1)
    assert len(ds) == 5 and ds[0]["target"].shape == (2, 3, 128, 128)
    # Importing again adds to the dataset; the same name again needs overwrite.
    with pytest.raises(DataError, match=r"run_000: sequence exists already \(overwrite=true replaces it\)"):
        import_theta(cfg)
    cfg.name, cfg.time_offset, cfg.max_gap = "late", 0.3, 0.5
    assert import_theta(cfg).sequences == {"late": 6}  # frames 0.0-0.5 s shifted onto 0.3-0.8 s
    assert (tmp_path / "gs" / "splits" / "train.txt").read_text().splitlines() == [
        "run_000",
        "run_001",
        "late",
    ]
    # overwrite replaces every sequence of the earlier import of that name, in the splits too
    cfg.name, cfg.time_offset, cfg.overwrite = "run", 0.0, True
    assert import_theta(cfg).sequences == {"run": 6}
    assert (tmp_path / "gs" / "splits" / "train.txt").read_text().splitlines() == ["late", "run"]
    assert not (tmp_path / "gs" / "run_000").exists()


def test_bad_inputs_are_named(tmp_path):
    frames = write_frames(tmp_path / "raw", [theta_frame(), np.zeros((720, 1279, 3), np.uint8)])
    log = write_log(tmp_path / "v.csv", np.arange(0.0, 1.01, 0.1))
    cfg = ThetaImportConfig(
        input=str(frames), velocities=str(log), out=str(tmp_path / "gs"), fps=10.0, progress=False
    )
    with pytest.raises(DataError, match=r"raw/1.png: frame size 1279x720, expected 1280x720 \(frame_size\)"):
        import_theta(cfg)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,v,omega\n0.0,0.1,0\n0.5,0.1,0\n0.4,0.1,0\n")
    cfg.velocities = str(bad)
    with pytest.raises(DataError, match=r"bad.csv, line 4: time 0.4 does not increase"):
        import_theta(cfg)
    bad.write_text("stamp,v,omega\n0.0,0.1,0\n")
    with pytest.raises(DataError, match=r"bad.csv: missing column\(s\) \['time'\]"):
        import_theta(cfg)
    cfg.velocities, cfg.fps = str(log), None
    with pytest.raises(DataError, match=r"an image folder needs exactly one of times=<file> or fps=<rate>"):
        import_theta(cfg)


def test_command_line_imports_a_video(tmp_path):
    video = tmp_path / "run1.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (1280, 720))
    for i in range(5):
        writer.write(theta_frame(10 * i))
    writer.release()
    log = write_log(tmp_path / "v.csv", np.arange(0.0, 0.35, 0.05))
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    cmd = [
        sys.executable,
        "-m",
        "depth360.data.import_theta",
        f"input={video}",
        f"velocities={log}",
        f"out={tmp_path / 'gs'}",
        "progress=false",
    ]
    run = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (
        "wrote run1 (4 frames); dropped 0 before and 1 after" in run.stdout
    )  # CAP_PROP_POS_MSEC 0.0 .. 0.4 s
    assert not (tmp_path / "outputs").exists()  # Hydra writes nothing beside the data
    rows = list(csv.DictReader((tmp_path / "gs" / "run1" / "velocities.csv").open()))
    np.testing.assert_allclose([float(r["time"]) for r in rows], [0.0, 0.1, 0.2, 0.3], atol=1e-6)


def test_command_line_errors_exit_with_the_message(tmp_path, monkeypatch, capsys):
    from depth360.data.import_theta import main

    log = write_log(tmp_path / "v.csv", [0.0, 0.1])
    args = [
        f"input={tmp_path / 'missing.avi'}",
        f"velocities={log}",
        f"out={tmp_path / 'gs'}",
        "progress=false",
    ]
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["import_theta", *args])
    with pytest.raises(SystemExit) as exit_info:
        main()
    assert exit_info.value.code == 1 and "missing.avi: input must be a video" in capsys.readouterr().err


def test_frame_times_within_float_rounding_of_the_log_ends_are_inside():
    """OpenCV gives frame 7 of a 5 fps video 1400.0000000000002 ms: still the log's last sample (1.4 s),
    not a frame after the log; a millisecond past it is after."""
    from depth360.data.import_theta import log_position

    times = np.array([0.0, 0.2, 0.4, 1.0, 1.2, 1.4])
    assert log_position(1400.0000000000002 / 1000.0, times, 0.5) == "inside"
    assert log_position(-1e-9, times, 0.5) == "inside"
    assert log_position(1.401, times, 0.5) == "after" and log_position(-0.001, times, 0.5) == "before"
    assert log_position(0.7, times, 0.5) == "in_gaps" and log_position(0.3, times, 0.5) == "inside"
