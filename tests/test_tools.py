"""The evaluation, prediction and export tools (``python -m depth360.eval | predict | export``).

One checkpoint, trained in two steps on the tiny built-in data (``helpers_tools.trained_checkpoint``),
serves every test: the numbers do not need a good model, only a real one.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml
from helpers_tools import TINY_DATA, compose_tool, trained_checkpoint

from depth360.cameras import AxisymmetricCamera, Lens, axisymmetric_from_lens, pixel_grid, uv_to_pixel_index
from depth360.data.io import DataError
from depth360.geometry import CameraRig, robot_frame_points
from depth360.inference import Depth360Deploy, load_model, output_differences, reference_outputs
from depth360.io_ply import read_ply, write_ply
from depth360.metrics import format_table

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-4


@pytest.fixture(scope="module")
def trained(tmp_path_factory, sim_cache):
    return trained_checkpoint(tmp_path_factory, sim_cache)


@pytest.fixture(scope="module")
def frames(sim_cache) -> list[Path]:
    """The tiny set's test images (64x32 spherical: two 32x32 lenses)."""
    files = sorted((sim_cache / "sim-tiny" / "pairs" / "test_000" / "rgb").glob("*.png"))
    assert len(files) >= 3
    return files


def _env(sim_cache: Path) -> dict[str, str]:
    return {**os.environ, "DEPTH360_CACHE": str(sim_cache), "WANDB_MODE": "offline"}


def _predict(trained, inp: Path, out: Path, *extra: str) -> dict:
    from depth360.predict import run

    cfg = compose_tool(
        "predict", [f"ckpt={trained.ckpt}", f"input={inp}", f"out={out}", "progress=false", *extra]
    )
    return run(cfg)


# ------------------------------------------------------------------------------------------ eval
def test_eval_cli_writes_the_table_of_the_training_runs_test(trained, sim_cache, tmp_path):
    """`python -m depth360.eval` on the same weights and data reproduces train.py's test numbers."""
    out = tmp_path / "eval"
    cmd = [
        sys.executable,
        "-m",
        "depth360.eval",
        f"ckpt={trained.ckpt}",
        *TINY_DATA,
        f"paths.cache_dir={sim_cache}",
        f"out={out}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
        "trainer.enable_progress_bar=false",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(sim_cache), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    saved = json.loads((out / "results.json").read_text())
    metrics = saved["metrics"]
    expected = {k: v for k, v in trained.results.items() if k.startswith("test/")}
    assert set(metrics) == set(expected)
    for key, value in expected.items():
        assert metrics[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key
    # Raw and median-scaled rows, floor rows and the camera error vs the true lens are all there.
    for key in ("test/sim/abs_rel", "test/sim/abs_rel_ms", "test/sim/floor/a1", "test/real/rmse_ms"):
        assert key in metrics
    assert any("/camera/front/ray_err_max_deg" in k for k in metrics)
    table = format_table(metrics)
    assert table in proc.stdout
    assert table in (out / "results.md").read_text()
    assert "| sim (median-scaled) |" in table and "| real/floor |" in table


def test_eval_overrides_and_the_runs_own_data(trained, sim_cache, tmp_path):
    """evaluation.* overrides reach the test loop; data_from_checkpoint finds the run's data config."""
    from depth360.eval import run

    cfg = compose_tool(
        "eval",
        [
            f"ckpt={trained.ckpt}",
            "data_from_checkpoint=true",
            "evaluation.median_scaling=[true]",
            "camera.flip_average_at_eval=false",
            f"out={tmp_path}",
            f"paths.output_dir={tmp_path}",
            f"paths.cache_dir={sim_cache}",
            "trainer.enable_progress_bar=false",
        ],
    )
    results = run(cfg)
    assert "test/sim/abs_rel" not in results and "test/real/rmse" not in results  # only median-scaled
    for key in ("test/sim/abs_rel_ms", "test/real/a1_ms", "test/sim/floor/abs_rel_ms"):
        assert results[key] == pytest.approx(trained.results[key], rel=1e-6, abs=1e-9), key
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["evaluation"]["median_scaling"] == [True] and saved["flip_average_at_eval"] is False


# ------------------------------------------------------------------------------------------ predict
@pytest.fixture(scope="module")
def predicted_image(trained, frames, tmp_path_factory):
    out = tmp_path_factory.mktemp("pred_image")
    summary = _predict(trained, frames[0], out, "batch_size=2")
    return out, summary


def _lens_cameras(camera_json: dict) -> list[AxisymmetricCamera]:
    cams = []
    for name in ("front", "back"):
        p = camera_json["lenses"][name]["axisymmetric"]
        cams.append(AxisymmetricCamera(*(torch.tensor([p[k]], dtype=torch.float64) for k in "bhro")))
    return cams


def test_predict_image_writes_depth_points_and_camera(trained, predicted_image, frames, sim_cache):
    out, summary = predicted_image
    assert summary["frames"] == 1 and summary["skipped"] == []
    assert summary["mask"].endswith("mask.png")  # the training data's mask, found from the checkpoint
    # Every output at the input's size (32 x 64: two 32 px lenses), not the network's (64 px lenses).
    depth = np.load(out / "depth" / "000000.npy")
    assert depth.shape == (32, 64) and depth.dtype == np.float32
    colour = cv2.imread(str(out / "depth" / "000000.png"))
    assert colour.shape == (32, 64, 3)
    assert (colour[~np.isfinite(depth)] == 0).all() and colour[np.isfinite(depth)].any()
    side = cv2.imread(str(out / "vis" / "000000.png"))
    assert side.shape == (32, 128, 3)
    np.testing.assert_array_equal(side[:, 64:], colour)
    np.testing.assert_array_equal(side[:, :64], cv2.imread(str(frames[0])))
    # The mask PNG says which pixels have a prediction: exactly the finite ones of the .npy.
    valid = cv2.imread(str(out / "mask" / "000000.png"), cv2.IMREAD_GRAYSCALE)
    assert valid.shape == (32, 64) and set(np.unique(valid)) <= {0, 255}
    np.testing.assert_array_equal(valid == 255, np.isfinite(depth))
    # Masked pixels (the robot body, outside the image circle) are NaN.
    mask = cv2.imread(str(sim_cache / "sim-tiny" / "gs" / "mask.png"), cv2.IMREAD_GRAYSCALE) >= 128
    big = cv2.resize(mask.astype(np.float32), (64, 32), interpolation=cv2.INTER_AREA) >= 0.999
    assert np.isnan(depth[~big]).all() and np.isfinite(depth).sum() > 0.3 * depth.size
    cam = json.loads((out / "camera.json").read_text())
    assert cam["frames"] == 1 and cam["image_height"] == 32 and cam["image_width"] == 32
    for name in ("front", "back"):
        ocv = cam["lenses"][name]["opencv_fisheye"]
        assert np.asarray(ocv["K"]).shape == (3, 3) and len(ocv["D"]) == 4 and ocv["max_error_deg"] >= 0
        assert set(cam["lenses"][name]["parametric_fits"]) == {"ds", "eucm", "ucm"}
    # Kalibr camchains: cam0 front, cam1 back with the rig's back-from-front transform; errors reported.
    rig = load_model(trained.ckpt).rig
    T_bf = rig.T_rb(dtype=torch.float64) @ torch.linalg.inv(rig.T_rf(dtype=torch.float64))
    for model, n_intrinsics in (("ds", 6), ("eucm", 6), ("omni", 5), ("equidistant", 4)):
        chain = yaml.safe_load((out / f"camchain_{model}.yaml").read_text())
        assert set(chain) == {"cam0", "cam1"} and "T_cn_cnm1" not in chain["cam0"]
        assert len(chain["cam0"]["intrinsics"]) == n_intrinsics and chain["cam1"]["resolution"] == [32, 32]
        np.testing.assert_allclose(chain["cam1"]["T_cn_cnm1"], T_bf.numpy(), atol=1e-9)
        assert chain["cam0"]["max_ray_angle_error_deg"] >= 0
        if model != "equidistant":
            fit = cam["lenses"]["front"]["parametric_fits"][{"omni": "ucm"}.get(model, model)]
            assert chain["cam0"]["max_ray_angle_error_deg"] == pytest.approx(fit["max_error_deg"])


def test_point_cloud_lies_at_the_predicted_depth_along_the_lens_rays(trained, predicted_image):
    """Every PLY point, moved back into its lens's frame, projects through that lens's predicted camera to
    a pixel whose predicted Z-depth is the point's Z; front points are ahead of the camera (x_r > l_cam),
    back points behind it."""
    out, _ = predicted_image
    depth = np.load(out / "depth" / "000000.npy")
    points, colors = read_ply(out / "points" / "000000.ply")
    assert colors is not None and colors.shape == points.shape
    assert len(points) == np.isfinite(depth).sum()
    rig = load_model(trained.ckpt).rig
    cams = _lens_cameras(json.loads((out / "camera.json").read_text()))
    p_r = torch.from_numpy(points.astype(np.float64)).T.unsqueeze(0)  # (1, 3, N)
    p_f = (rig.T_rf(dtype=torch.float64)[:3, :3] @ p_r[0] + rig.T_rf(dtype=torch.float64)[:3, 3:]).unsqueeze(
        0
    )
    front = p_f[0, 2] > 0
    assert (p_r[0, 0, front] > rig.l_cam).all() and (p_r[0, 0, ~front] < rig.l_cam).all()
    for lens, (T, sel) in enumerate(
        ((rig.T_rf(dtype=torch.float64), front), (rig.T_rb(dtype=torch.float64), ~front))
    ):
        p = T[:3, :3] @ p_r[0][:, sel] + T[:3, 3:]  # lens frame
        assert (p[2] > 0).all()
        uv, valid = cams[lens].project_points(p.T.unsqueeze(0))
        assert bool(valid.all())
        s = depth.shape[0]  # lens size of the outputs (the input's)
        col, row = uv_to_pixel_index(uv[0], s, s).unbind(-1)
        z_pred = torch.from_numpy(depth[:, s * lens : s * (lens + 1)].astype(np.float64))[row, col]
        np.testing.assert_allclose(z_pred.numpy(), p[2].numpy(), rtol=1e-4)
        assert int(sel.sum()) == int(np.isfinite(depth[:, s * lens : s * (lens + 1)]).sum())


def test_opencv_export_agrees_with_the_model_rays(predicted_image):
    """camera_opencv.yaml loads back in OpenCV; cv2.fisheye.undistortPoints with its K, D gives the
    learned camera's rays to within the reported max ray-angle error."""
    out, _ = predicted_image
    cam_json = json.loads((out / "camera.json").read_text())
    fs = cv2.FileStorage(str(out / "camera_opencv.yaml"), cv2.FILE_STORAGE_READ)
    assert fs.getNode("model").string() == "opencv_fisheye"
    size = int(fs.getNode("image_width").real())
    for lens, cam in zip(("front", "back"), _lens_cameras(cam_json)):
        K, D = fs.getNode(f"{lens}_K").mat(), fs.getNode(f"{lens}_D").mat()
        err_deg = fs.getNode(f"{lens}_max_error_deg").real()
        ocv = cam_json["lenses"][lens]["opencv_fisheye"]
        np.testing.assert_allclose(K, ocv["K"])
        np.testing.assert_allclose(D.ravel(), ocv["D"])
        rays, valid = cam.rays(size, size)
        rays = rays[0].reshape(3, -1).T
        rays = rays / rays.norm(dim=1, keepdim=True)
        theta = torch.acos(rays[:, 2].clamp(-1, 1))
        keep = valid.reshape(-1) & (theta < math.radians(ocv["max_theta_deg"]))
        assert keep.float().mean() > 0.5
        grid = pixel_grid(size, size, dtype=torch.float64).reshape(-1, 2)[keep]
        px = ((grid + 1) * size / 2 - 0.5).numpy().reshape(-1, 1, 2)
        und = cv2.fisheye.undistortPoints(px, K, D)[:, 0]
        cv_rays = np.concatenate([und, np.ones((len(und), 1))], 1)
        cv_rays /= np.linalg.norm(cv_rays, axis=1, keepdims=True)
        angle = np.degrees(np.arccos(np.clip((cv_rays * rays[keep].numpy()).sum(1), -1, 1)))
        assert angle.max() <= err_deg + 0.02, (lens, angle.max(), err_deg)
        check = cam_json["lenses"][lens]["opencv_check"]
        assert check["failed_pixels"] == 0 and check["pixels"] == int(keep.sum())
        assert check["max_error_deg"] == pytest.approx(angle.max(), abs=1e-6)


def test_predict_folder_skips_and_reports_a_corrupt_file(trained, frames, tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(frames[:3]):
        (folder / f"frame_{i:02d}.png").write_bytes(f.read_bytes())
    (folder / "frame_01b.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not an image")
    (folder / "notes.txt").write_text("not a frame")
    out = tmp_path / "out"
    summary = _predict(trained, folder, out, "batch_size=2", "ply_format=ascii")
    printed = capsys.readouterr().out
    assert summary["frames"] == 3
    assert [s["frame"] for s in summary["skipped"]] == ["frame_01b"]
    assert "corrupt" in summary["skipped"][0]["reason"] and "frame_01b.png" in summary["skipped"][0]["reason"]
    assert "skipped frame_01b" in printed and "1 skipped" in printed
    assert sorted(p.name for p in (out / "depth").glob("*.npy")) == [f"frame_{i:02d}.npy" for i in range(3)]
    for i in range(3):
        pts, cols = read_ply(out / "points" / f"frame_{i:02d}.ply")
        assert (out / "points" / f"frame_{i:02d}.ply").read_bytes().startswith(b"ply\nformat ascii 1.0")
        assert len(pts) == np.isfinite(np.load(out / "depth" / f"frame_{i:02d}.npy")).sum() > 0
    assert json.loads((out / "summary.json").read_text())["skipped"][0]["frame"] == "frame_01b"
    assert json.loads((out / "camera.json").read_text())["frames"] == 3


def test_predict_video(trained, frames, tmp_path):
    video = tmp_path / "run.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (64, 32))
    assert writer.isOpened()
    for f in (frames * 2)[:5]:
        writer.write(cv2.imread(str(f)))
    writer.release()
    out = tmp_path / "out"
    summary = _predict(trained, video, out, "batch_size=2", "write.png=false")
    assert summary["kind"] == "video" and summary["frames"] == 5 and summary["skipped"] == []
    names = sorted(p.stem for p in (out / "depth").glob("*.npy"))
    assert names == [f"run_{i:06d}" for i in range(5)]
    assert not list((out / "depth").glob("*.png")) and not (out / "vis").exists()
    assert all(np.load(out / "depth" / f"{n}.npy").shape == (32, 64) for n in names)
    assert len(list((out / "points").glob("*.ply"))) == 5
    # The input | depth video: one frame per input frame, at the input's rate.
    assert summary["files"] == [str(out / "depth.mp4")]
    cap = cv2.VideoCapture(str(out / "depth.mp4"))
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(5.0)
    shown = []
    while True:
        ok, image = cap.read()
        if not ok:
            break
        shown.append(image)
    cap.release()
    assert len(shown) == 5 and shown[0].shape == (32, 128, 3)


def _average_ranks(x: np.ndarray) -> np.ndarray:
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    return ((ends - counts + ends - 1) / 2.0)[inverse]


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(_average_ranks(a), _average_ranks(b))[0, 1])


def _magma_index(rgb: np.ndarray) -> np.ndarray:
    """``(N, 3)`` uint8 RGB of the magma colour map -> its index 0..255 (nearest colour)."""
    lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_MAGMA)[:, 0, ::-1]
    dist = ((rgb[:, None, :].astype(np.int32) - lut[None].astype(np.int32)) ** 2).sum(-1)
    return dist.argmin(1)


def test_depth_colour_follows_the_gt_range_of_a_simulator_frame(sim_cache):
    """Fed the GT depth of a simulator frame, the colour image shows the scene: its colour (magma index,
    near bright) is rank-correlated with the GT range at >= 0.8 in magnitude; no-depth pixels are black.
    Inverse Z-depth normalised over the image (the old picture) loses the scene to the fisheye rim."""
    from depth360.data.io import read_camera_json, read_depth
    from depth360.data.transforms import range_per_z
    from depth360.predict import colorize_range

    pairs = sim_cache / "sim-tiny" / "pairs" / "test_000"
    z = read_depth(pairs / "depth" / "000000.png")
    factor = range_per_z(read_camera_json(pairs / "camera.json"), z.shape, 2)
    rng, valid = z * factor, (z > 0) & (factor > 0)
    colour = colorize_range(rng, valid)
    assert colour.shape == (*z.shape, 3) and (colour[~valid] == 0).all()
    index = _magma_index(colour[valid])
    assert _spearman(index, rng[valid]) <= -0.8
    assert np.ptp(index) > 200  # the percentile range spans the colour map
    with pytest.raises(ValueError, match="percentiles"):
        colorize_range(rng, valid, (50.0, 10.0))


def test_depth_at_size_keeps_the_range_along_the_rays():
    """Resampling a prediction to the input size interpolates range, not Z: a constant range stays
    constant at every valid output pixel (Z falls towards the rim), invalid pixels never bleed in,
    outputs stay inside the camera's view, and the same size is the identity."""
    from depth360.inference import depth_at_size

    cam = axisymmetric_from_lens(Lens.from_fov("equidistant", 190.0, circle_radius=0.95), 32)
    rays, in_view = cam.rays(16, 16)
    z = (2.0 / rays.norm(dim=1, keepdim=True)).unsqueeze(1)  # (1, 1, 1, 16, 16): range 2 m
    valid = in_view.unsqueeze(1).clone()
    valid[..., :8] = False  # the left half has no prediction
    z = torch.where(valid, z, torch.full_like(z, 1e3))
    out, ok = depth_at_size(z, valid, [cam], (48, 48))
    assert out.shape == (1, 1, 1, 48, 48) and ok.dtype == torch.bool
    rays_out, view_out = cam.rays(48, 48)
    assert bool((ok[:, 0] <= view_out).all()) and not bool(ok[..., :20].any()) and int(ok.sum()) > 300
    rng = (out[:, 0] * rays_out.norm(dim=1, keepdim=True))[ok[:, 0]]
    torch.testing.assert_close(rng, torch.full_like(rng, 2.0), rtol=1e-4, atol=1e-4)
    same, same_ok = depth_at_size(z, valid, [cam], (16, 16))
    assert torch.equal(same_ok, valid) and torch.equal(same[valid], z[valid])
    with pytest.raises(ValueError, match="cameras"):
        depth_at_size(z, valid, [cam, cam], (48, 48))


def test_predict_writes_a_rerun_recording_of_a_video(trained, sim_cache, tmp_path):
    """A 20-frame simulator video with write.rerun=true: recording.rrd loads with the Rerun SDK and holds,
    on the frame timeline, both lenses' images and depth, the fused point cloud under the robot's pose
    and the trajectory, one entry per frame."""
    from rerun.chunk import RrdReader

    files = sorted((sim_cache / "sim-tiny" / "gs").glob("*/images/*.jpg"))[:20]
    assert len(files) == 20
    video = tmp_path / "walk.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 32))
    for f in files:
        writer.write(cv2.resize(cv2.imread(str(f)), (64, 32), interpolation=cv2.INTER_AREA))
    writer.release()
    out = tmp_path / "out"
    summary = _predict(trained, video, out, "write.rerun=true", "write.ply=false", "batch_size=8")
    assert summary["frames"] == 20 and str(out / "recording.rrd") in summary["files"]
    store = RrdReader(out / "recording.rrd").store()
    paths = set(store.schema().entity_paths())
    for entity in (
        "/images/front",
        "/images/back",
        "/images/front/depth",
        "/images/back/depth",
        "/world/robot",
        "/world/robot/points",
        "/world/trajectory",
    ):
        assert entity in paths, (entity, sorted(paths))
    rows: dict[str, int] = {}  # the summary lists one line per chunk
    for line in store.summary().splitlines():
        if "rows=" in line:
            rows[line.split()[0]] = rows.get(line.split()[0], 0) + int(line.split("rows=")[1].split()[0])
    assert rows["/world/robot/points"] == 20 and rows["/images/front/depth"] == 20


def test_robot_frame_points_of_a_constant_depth():
    """Known lenses, Z = 2 m everywhere: front points at x_r = l_cam + 2, back at l_cam - 2, each along its
    pixel's ray; right of centre is -y_r for the front lens and +y_r for the back lens (REP-103)."""
    rig = CameraRig(h_cam=0.57, l_cam=0.12)
    cam = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0, circle_radius=0.95), 32)
    depth = torch.full((1, 2, 1, 16, 16), 2.0)
    points, in_view = robot_frame_points(depth, [cam, cam], [rig.T_rf(), rig.T_rb()])
    assert points.shape == (1, 2, 3, 16, 16) and in_view.shape == (1, 2, 1, 16, 16)
    v = in_view[0, :, 0]
    assert v.float().mean() > 0.6
    x, y, z = points[0, :, 0], points[0, :, 1], points[0, :, 2]
    torch.testing.assert_close(x[0][v[0]], torch.full_like(x[0][v[0]], 0.12 + 2.0))
    torch.testing.assert_close(x[1][v[1]], torch.full_like(x[1][v[1]], 0.12 - 2.0))
    rays, _ = cam.rays(16, 16)
    centre = torch.tensor([0.12, 0.0, 0.57]).view(3, 1, 1)
    for lens, sign in ((0, 1.0), (1, -1.0)):
        rel = points[0, lens] - centre  # camera centre -> point
        # front: x_cam = -y_r, y_cam = -z_r, z_cam = x_r; the back lens mirrors x and z.
        expected = torch.stack([sign * 2 * rays[0, 2], -sign * 2 * rays[0, 0], -2 * rays[0, 1]])
        torch.testing.assert_close(rel[:, v[lens]], expected[:, v[lens]], rtol=1e-5, atol=1e-5)
    right = torch.zeros(16, 16, dtype=torch.bool)
    right[:, 9:] = True
    assert (y[0][right & v[0]] < 0).all() and (y[1][right & v[1]] > 0).all()
    bottom = torch.zeros(16, 16, dtype=torch.bool)
    bottom[9:] = True
    assert (z[0][bottom & v[0]] < 0.57).all() and (z[1][bottom & v[1]] < 0.57).all()


@pytest.mark.parametrize("binary", [True, False])
def test_ply_round_trip(tmp_path, binary):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(50, 3)).astype(np.float32)
    cols = rng.integers(0, 256, size=(50, 3)).astype(np.uint8)
    path = write_ply(tmp_path / "p.ply", pts, cols, binary=binary, comments=("test",))
    got, got_cols = read_ply(path)
    np.testing.assert_allclose(got, pts, rtol=1e-6)
    np.testing.assert_array_equal(got_cols, cols)
    empty, _ = read_ply(write_ply(tmp_path / "e.ply", np.zeros((0, 3)), np.zeros((0, 3)), binary=binary))
    assert empty.shape == (0, 3)
    if binary:
        (tmp_path / "t.ply").write_bytes(path.read_bytes()[:-10])
        with pytest.raises(ValueError, match="truncated"):
            read_ply(tmp_path / "t.ply")
    with pytest.raises(ValueError, match="non-finite"):
        write_ply(tmp_path / "n.ply", np.full((2, 3), np.nan))


# ------------------------------------------------------------------------------------------ export
def _check_diffs(diffs: dict[str, float]) -> None:
    for name, value in diffs.items():
        if name != "points_rel":
            assert value <= TOL, (name, value)


def test_torchscript_export_matches_eager(trained, frames, tmp_path):
    from depth360.export import load_torchscript, run

    out = tmp_path / "depth360.pt"
    cfg = compose_tool(
        "export",
        [f"ckpt={trained.ckpt}", "format=torchscript", f"out={out}", "batch_size=2", f"sample={frames[0]}"],
    )
    report = run(cfg)
    assert report["lookup"] == "active" and report["outputs"] == [
        "depth",
        "points",
        "valid",
        "b",
        "h",
        "r",
        "o",
    ]
    _check_diffs(report["max_abs_diff"])
    assert json.loads(Path(str(out) + ".json").read_text())["max_abs_diff"] == report["max_abs_diff"]
    extra = {"depth360.json": ""}
    torch.jit.load(str(out), _extra_files=extra)
    assert json.loads(extra["depth360.json"])["lens_size"] == [64, 64]
    # Another input than the traced one: nothing of the example is baked into the graph.
    model = load_model(trained.ckpt)
    x = torch.rand(2, 3, 64, 128, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        got = load_torchscript(out)(x)
    _check_diffs(output_differences(reference_outputs(model, x), dict(zip(report["outputs"], got))))
    assert got[0].shape == (2, 2, 64, 64) and got[1].shape == (2, 2, 3, 64, 64) and got[3].shape == (2, 2, 33)
    # What depth360.eval exported=<file> feeds the test loop: the networks' views, from the file; three
    # images through a batch-2 export (the last batch padded).
    from depth360.exported import ExportedViews

    lenses = torch.rand(3, 2, 3, 64, 64, generator=torch.Generator().manual_seed(4))
    views = ExportedViews(out, model)(lenses)
    with torch.inference_mode():
        expected = model.predict_eval_views(lenses)
    for got_view, want in zip(views[:3], expected[:3]):
        assert got_view.shape == want.shape and torch.allclose(got_view, want, atol=TOL, rtol=TOL)
    for got_cam, want_cam in zip(views[3], expected[3]):
        assert torch.allclose(got_cam.o, want_cam.o, atol=TOL) and torch.allclose(
            got_cam.b, want_cam.b, atol=TOL
        )


def test_onnx_export_matches_eager(trained, tmp_path):
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (pip install onnxruntime)")
    from depth360.export import onnx_session, run, run_onnx

    out = tmp_path / "depth360.onnx"
    report = run(compose_tool("export", [f"ckpt={trained.ckpt}", "format=onnx", f"out={out}"]))
    # searchsorted is translated (the active lookup, exactly), not replaced by the min lookup.
    assert report["lookup"] == "active" and report["notes"] == []
    _check_diffs(report["max_abs_diff"])
    model = load_model(trained.ckpt)
    x = torch.rand(1, 3, 64, 128, generator=torch.Generator().manual_seed(2))
    got = run_onnx(onnx_session(out, threads=2), x)
    _check_diffs(output_differences(reference_outputs(model, x), dict(zip(report["outputs"], got))))


def test_min_lookup_gives_the_same_values(trained):
    """The paper's min-over-lines lookup (the ONNX fallback) equals the searchsorted lookup."""
    model = load_model(trained.ckpt)
    x = torch.rand(2, 3, 64, 128, generator=torch.Generator().manual_seed(3))
    wrapper = Depth360Deploy(model, lookup="min").eval()
    with torch.inference_mode():
        got = wrapper(x)
    _check_diffs(output_differences(reference_outputs(model, x), dict(zip(wrapper.output_names, got))))


# ------------------------------------------------------------------------------------------ int8
def _eval(trained, sim_cache, tmp_path, *extra: str) -> dict[str, float]:
    from depth360.eval import run

    overrides = [f"ckpt={trained.ckpt}", "data_from_checkpoint=true", f"out={tmp_path}"]
    overrides += [f"paths.output_dir={tmp_path}", f"paths.cache_dir={sim_cache}"]
    return run(compose_tool("eval", [*overrides, "trainer.enable_progress_bar=false", *extra]))


def test_int8_export_and_the_evaluation_of_exported_files(trained, frames, sim_cache, tmp_path):
    """quantize=int8 writes a quantized graph (and keeps the float one); depth360.eval exported=<file>
    reproduces the networks' numbers from the float export and stays close with the int8 one."""
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (pip install onnxruntime)")
    import onnx

    from depth360.export import run

    out = tmp_path / "m.onnx"
    calib = ["quantize=int8", f"calibration.input={frames[0].parent}", "calibration.count=4"]
    # batch 3: the calibration's last batch and the evaluation's batches of 4 are padded
    report = run(
        compose_tool("export", [f"ckpt={trained.ckpt}", "format=onnx", f"out={out}", "batch_size=3", *calib])
    )
    q = report["quantize"]
    assert q["calibration_frames"] == 6 and q["convs_int8"] >= 20 and q["convs_float"] == 0  # no head here
    assert q["depth_rel_diff"]["p95"] <= 0.05 and q["depth_rel_diff"]["median"] > 0  # changed, slightly
    ops = [n.op_type for n in onnx.load(str(out)).graph.node]
    assert ops.count("QuantizeLinear") > 0 and ops.count("DequantizeLinear") > ops.count("Conv")
    float_file = Path(q["float_file"])
    assert float_file.name == "m.fp32.onnx" and "QuantizeLinear" not in [
        n.op_type for n in onnx.load(str(float_file)).graph.node
    ]
    plain = _eval(trained, sim_cache, tmp_path / "e0")
    from_float = _eval(trained, sim_cache, tmp_path / "e1", f"exported={float_file}")
    from_int8 = _eval(trained, sim_cache, tmp_path / "e2", f"exported={out}")
    assert set(from_float) == set(plain) == set(from_int8)
    for key, value in plain.items():
        assert from_float[key] == pytest.approx(value, rel=1e-4, abs=1e-5), key
    assert from_int8["test/sim/abs_rel"] == pytest.approx(plain["test/sim/abs_rel"], abs=0.02)
    assert from_int8["test/sim/abs_rel"] != plain["test/sim/abs_rel"]
    assert json.loads((tmp_path / "e2" / "results.json").read_text())["exported"] == str(out)


def test_int8_keeps_the_camera_head_in_float(tmp_path):
    """With the paper's per-image head, the head's convs (and the flip pass's) stay float."""
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (pip install onnxruntime)")
    import onnx

    from depth360.export import export_onnx, quantize_int8
    from depth360.module import Depth360Module

    torch.manual_seed(0)
    model = Depth360Module(lens_size=(64, 64), camera={"model": "learned"}).eval()
    x = torch.rand(1, 3, 64, 128, generator=torch.Generator().manual_seed(0))
    export_onnx(Depth360Deploy(model).eval(), x, tmp_path / "f.onnx")
    info = quantize_int8(tmp_path / "f.onnx", tmp_path / "q.onnx", [x.numpy()])
    graph = onnx.load(str(tmp_path / "q.onnx")).graph
    produced_by = {o: n.op_type for n in graph.node for o in n.output}
    weights = {
        n.input[1]: produced_by.get(n.input[1], "initializer") for n in graph.node if n.op_type == "Conv"
    }
    head = [op for name, op in weights.items() if name.startswith("camera.")]
    rest = [op for name, op in weights.items() if not name.startswith("camera.")]
    assert head and set(head) == {"initializer"} and info["convs_float"] == 6  # 3 convs, image + mirror
    assert rest and set(rest) == {"DequantizeLinear"}


def test_int8_and_exported_bad_inputs_are_errors(trained, frames, tmp_path):
    pytest.importorskip("onnxruntime", reason="onnxruntime is not installed (pip install onnxruntime)")
    from depth360.export import run
    from depth360.exported import ExportedViews

    base = [f"ckpt={trained.ckpt}", f"out={tmp_path / 'm.onnx'}"]
    with pytest.raises(ValueError, match=r"quantize=int8: calibration\.input: expected spherical images"):
        run(compose_tool("export", [*base, "format=onnx", "quantize=int8"]))
    with pytest.raises(ValueError, match="quantize=int8: needs format=onnx"):
        run(compose_tool("export", [*base, "format=torchscript", "quantize=int8"]))
    with pytest.raises(ValueError, match=r"quantize: expected null or 'int8', got 'int4'"):
        run(compose_tool("export", [*base, "format=onnx", "quantize=int4"]))
    folder = tmp_path / "calib"
    folder.mkdir()
    (folder / "000.png").write_bytes(frames[0].read_bytes())
    (folder / "001.png").write_bytes(b"not a png")
    calib = ["format=onnx", "quantize=int8", f"calibration.input={folder}"]
    with pytest.raises(DataError, match=r"calibration\.input: .*001\.png"):
        run(compose_tool("export", [*base, *calib]))
    model = load_model(trained.ckpt)
    with pytest.raises(FileNotFoundError, match=r"exported: no such file: .*nope\.onnx"):
        ExportedViews(tmp_path / "nope.onnx", model)
    from depth360.export import export_onnx
    from depth360.module import Depth360Module

    other = Depth360Module(lens_size=(64, 96)).eval()
    export_onnx(Depth360Deploy(other).eval(), torch.rand(1, 3, 64, 192), tmp_path / "other.onnx")
    with pytest.raises(ValueError, match=r"exported: .*other\.onnx takes images of shape \[1, 3, 64, 192\]"):
        ExportedViews(tmp_path / "other.onnx", model)


# ------------------------------------------------------------------------------------------ bad input
def test_missing_checkpoint_is_an_error_naming_it(tmp_path, sim_cache):
    from depth360 import eval as eval_tool
    from depth360 import export, predict

    missing = tmp_path / "nope.ckpt"
    with pytest.raises(FileNotFoundError, match=r"ckpt: no such checkpoint file: .*nope\.ckpt"):
        eval_tool.run(compose_tool("eval", [f"ckpt={missing}", f"paths.output_dir={tmp_path}"]))
    with pytest.raises(FileNotFoundError, match="ckpt: no such checkpoint file"):
        predict.run(compose_tool("predict", [f"ckpt={missing}", f"input={tmp_path}", f"out={tmp_path}"]))
    with pytest.raises(FileNotFoundError, match="ckpt: no such checkpoint file"):
        export.run(compose_tool("export", [f"ckpt={missing}"]))
    junk = tmp_path / "junk.ckpt"
    junk.write_text("not a checkpoint")
    with pytest.raises(ValueError, match=r"ckpt: .*junk\.ckpt is not a readable PyTorch checkpoint"):
        export.run(compose_tool("export", [f"ckpt={junk}"]))
    # The command line reports it too.
    cmd = [
        sys.executable,
        "-m",
        "depth360.predict",
        f"ckpt={missing}",
        f"input={tmp_path}",
        f"out={tmp_path}",
    ]
    cmd.append(f"hydra.run.dir={tmp_path / 'hydra'}")
    proc = subprocess.run(cmd, cwd=ROOT, env=_env(sim_cache), capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "ckpt: no such checkpoint file" in proc.stderr


def test_unknown_format_is_an_error(trained):
    from depth360.export import run

    with pytest.raises(ValueError, match=r"format: expected one of \['torchscript', 'onnx'\], got 'tflite'"):
        run(compose_tool("export", [f"ckpt={trained.ckpt}", "format=tflite"]))


def test_bad_inputs_are_errors_naming_the_file(trained, tmp_path):
    square = tmp_path / "square.png"
    cv2.imwrite(str(square), np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(DataError, match=r"input: .*square\.png: wrong aspect ratio 64x64 \(1\.000:1\).*2:1"):
        _predict(trained, square, tmp_path / "o1")
    with pytest.raises(FileNotFoundError, match=r"input: no such image, folder or video: .*missing\.png"):
        _predict(trained, tmp_path / "missing.png", tmp_path / "o2")
    with pytest.raises(DataError, match=r"mask: .*square\.png: wrong aspect ratio"):
        _predict(trained, square, tmp_path / "o3", f"mask={square}")
    with pytest.raises(ValueError, match="ply_format: expected 'binary' or 'ascii'"):
        _predict(trained, square, tmp_path / "o4", "ply_format=xyz")
    # In a folder, such a frame is skipped; a folder with nothing usable is an error.
    folder = tmp_path / "folder"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(DataError, match=r"input: no frame of .*folder could be used \(1 skipped"):
        _predict(trained, folder, tmp_path / "o5")


def test_single_lens_pinhole_model_takes_single_images(tmp_path):
    """A one-lens pinhole model (KITTI-style) predicts from plain 3:1 images: depth, a front-only cloud and
    its K in pixels of the input."""
    import lightning as L

    from depth360.module import Depth360Module
    from depth360.predict import run

    model = Depth360Module(
        lens_size=(64, 192),
        n_lenses=1,
        camera={"model": "pinhole", "pinhole": [1.16, 3.84, 0.0, 0.0]},
        loss={"blending": False},
    )
    ckpt = tmp_path / "pinhole.ckpt"
    torch.save(
        {
            "state_dict": model.state_dict(),
            "hyper_parameters": dict(model.hparams),
            "pytorch-lightning_version": L.__version__,
        },
        ckpt,
    )
    image = tmp_path / "street.png"
    rng = np.random.default_rng(0)
    cv2.imwrite(str(image), rng.integers(0, 255, (128, 384, 3), dtype=np.uint8))
    out = tmp_path / "out"
    summary = run(compose_tool("predict", [f"ckpt={ckpt}", f"input={image}", f"out={out}", "progress=false"]))
    assert summary["frames"] == 1 and summary["mask"] is None
    depth = np.load(out / "depth" / "street.npy")
    assert depth.shape == (128, 384) and np.isfinite(depth).all()  # the input's size, not the network's
    points, _ = read_ply(out / "points" / "street.ply")
    assert len(points) == depth.size and (points[:, 0] > model.rig.l_cam).all()
    cam = json.loads((out / "camera.json").read_text())
    K = np.asarray(cam["lenses"]["front"]["opencv_pinhole"]["K"])
    np.testing.assert_allclose(K[[0, 1], [0, 1]], [1.16 * 384 / 2, 3.84 * 128 / 2])
    fs = cv2.FileStorage(str(out / "camera_opencv.yaml"), cv2.FILE_STORAGE_READ)
    assert fs.getNode("model").string() == "pinhole"
    np.testing.assert_allclose(fs.getNode("front_K").mat(), K)
    with pytest.raises(DataError, match=r"wrong aspect ratio 128x128 .*takes 3:1 images"):
        sq = tmp_path / "sq.png"
        cv2.imwrite(str(sq), np.zeros((128, 128, 3), np.uint8))
        run(compose_tool("predict", [f"ckpt={ckpt}", f"input={sq}", f"out={out}"]))


def test_checkpoint_run_config_sources(tmp_path):
    """The run's config comes from the checkpoint itself, else .hydra/config.yaml, else the CSV logger."""
    from depth360.inference import checkpoint_run_config

    ckpt = tmp_path / "run" / "checkpoints" / "last.ckpt"
    ckpt.parent.mkdir(parents=True)
    base = {"state_dict": {}, "hyper_parameters": {"lens_size": [64, 64]}}
    torch.save(base, ckpt)
    assert checkpoint_run_config(ckpt) is None
    csv = tmp_path / "run" / "csv" / "version_0" / "hparams.yaml"
    csv.parent.mkdir(parents=True)
    csv.write_text("data:\n  _target_: from.csv\n")
    assert checkpoint_run_config(ckpt).data._target_ == "from.csv"
    (tmp_path / "run" / ".hydra").mkdir()
    (tmp_path / "run" / ".hydra" / "config.yaml").write_text("data:\n  _target_: from.hydra\n")
    assert checkpoint_run_config(ckpt).data._target_ == "from.hydra"
    torch.save({**base, "depth360_config": {"data": {"_target_": "from.ckpt"}}}, ckpt)
    assert checkpoint_run_config(ckpt).data._target_ == "from.ckpt"


def test_lens_given_depth_reads_a_moved_run_from_where_it_is(tmp_path):
    """A run folder copied elsewhere resolves ``paths.output_dir`` to the copy, not to where it trained."""
    import importlib.util

    from hydra.core.hydra_config import HydraConfig

    path = ROOT / "scripts" / "lens_given_depth.py"
    spec = importlib.util.spec_from_file_location("lens_given_depth", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    moved = tmp_path / "moved" / "run"
    (moved / ".hydra").mkdir(parents=True)
    (moved / ".hydra" / "config.yaml").write_text(
        "paths:\n  output_dir: ${hydra:runtime.output_dir}\n  cwd: ${hydra:runtime.cwd}\n"
    )
    trained_at = tmp_path / "trained_here"
    (moved / ".hydra" / "hydra.yaml").write_text(
        f"hydra:\n  runtime:\n    cwd: {trained_at}\n    output_dir: {trained_at / 'run'}\n"
    )
    try:
        cfg = script.run_config(moved)
        assert cfg.paths.output_dir == str(moved.resolve())
        assert cfg.paths.cwd == str(trained_at)  # relative data paths still resolve where it trained
    finally:
        HydraConfig.instance().cfg = None
