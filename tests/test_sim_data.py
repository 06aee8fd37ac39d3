"""depth360.sim: the datasets it writes, their ground truth, the cache, the CLI and config errors."""

from __future__ import annotations

import filecmp
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from depth360.geometry import compose_se2, integrate_trajectory, invert_se2
from depth360.sim import (
    builtin_root,
    compose,
    ensure_builtin,
    generate,
    load_run,
    read_calib_file,
    spec_from_config,
)
from depth360.sim.consistency import View, warp_errors
from depth360.sim.generate import MARKER, build_scene, kitti_rig, make_jobs, process_count, rendered_mpix
from depth360.sim.kitti import PinholeRenderer
from depth360.sim.trajectory import plan_run

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(autouse=True)
def _one_thread():
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


def _tiny(**overrides):
    base = {"workers": 1, "progress": False}
    base.update(overrides)
    return compose("tiny", base)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    cfg = _tiny(
        **{
            "image.lens_size": 48,
            "domains.sim.write_sequences": True,
            "domains.sim.frames": 6,
            "domains.sim.stride": 1,
        }
    )
    out = tmp_path_factory.mktemp("sim") / "data"
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        paths = generate(cfg, out)
    finally:
        torch.set_num_threads(previous)
    return cfg, paths


def _read_rgb(path: Path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_COLOR)[..., ::-1].astype(np.float64) / 255.0


def _read_depth(path: Path) -> np.ndarray:
    d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert d.dtype == np.uint16
    return d.astype(np.float64) / 1000.0


def _read_mask(path: Path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127


def test_gs_layout(dataset):
    cfg, paths = dataset
    root = paths.gs_root
    meta = yaml.safe_load((root / "dataset.yaml").read_text())
    assert meta == {
        "format": "depth360-gs",
        "version": 1,
        "image_width": 96,
        "image_height": 48,
        "rig": {"h_cam": 0.57, "l_cam": 0.12, "back_offset": [0.0, 0.0, 0.0]},
    }
    mask = cv2.imread(str(root / "mask.png"), cv2.IMREAD_UNCHANGED)
    assert mask.shape == (48, 96) and mask.dtype == np.uint8 and set(np.unique(mask)) == {0, 255}
    splits = {s: (root / "splits" / f"{s}.txt").read_text().split() for s in ("train", "val", "test")}
    assert [len(v) for v in splits.values()] == [2, 1, 1]
    for name in sum(splits.values(), []):
        seq = root / name
        images = sorted((seq / "images").iterdir())
        assert [p.suffix for p in images] == [".jpg"] * 8
        assert cv2.imread(str(images[0])).shape == (48, 96, 3)
        header = (seq / "velocities.csv").read_text().splitlines()[0]
        assert header == "frame,time,v,omega"
        assert len((seq / "velocities.csv").read_text().strip().splitlines()) == 9
        assert len(list((seq / "depth").iterdir())) == 8 and len(list((seq / "floor").iterdir())) == 8
        cam = json.loads((seq / "camera.json").read_text())
        assert cam["image"] == {"lens_width": 48, "lens_height": 48}
        assert cam["lenses"]["front"]["lens"]["family"] == "equidistant"
        assert len(cam["lenses"]["back"]["axisymmetric"]["b"]) == 33
    # Splits use disjoint scenes: their images differ.
    a = _read_rgb(root / splits["train"][0] / "images" / "000000.jpg")
    b = _read_rgb(root / splits["test"][0] / "images" / "000000.jpg")
    assert np.abs(a - b).mean() > 0.02


def test_pairs_layout(dataset):
    _, paths = dataset
    root = paths.pairs_root
    meta = yaml.safe_load((root / "dataset.yaml").read_text())
    assert meta["format"] == "depth360-simpairs" and meta["depth_format"] == "png16_mm"
    envs = (root / "splits" / "train.txt").read_text().split()
    for env in envs:
        rgb = sorted((root / env / "rgb").iterdir())
        depth = sorted((root / env / "depth").iterdir())
        assert len(rgb) == len(depth) == 6
        d = _read_depth(depth[0])
        assert d.shape == (48, 96) and d.max() > 0.5
        mask = _read_mask(root / "mask.png")
        assert (d[mask] > 0).mean() > 0.99, "every valid pixel has depth"
        assert (root / env / "camera.json").is_file()


def test_velocities_reproduce_poses(dataset):
    _, paths = dataset
    seqs = [
        p
        for root in (paths.gs_root, paths.gs_sim_root)
        for p in root.iterdir()
        if (p / "velocities.csv").exists()
    ]
    assert len(seqs) == 8
    for seq in seqs:
        run = load_run(seq)
        assert np.all(np.diff(run["times"]) > 0)
        dt = torch.from_numpy(np.diff(run["times"]))[None]
        rel = integrate_trajectory(
            torch.from_numpy(run["v"][:-1])[None], torch.from_numpy(run["omega"][:-1])[None], dt
        )[0]
        poses = torch.from_numpy(run["poses"])
        gt_rel = compose_se2(invert_se2(poses[0]).expand_as(poses), poses)
        assert float((rel[:, :2] - gt_rel[:, :2]).abs().max()) <= 1e-5
        yaw_err = torch.remainder(rel[:, 2] - gt_rel[:, 2] + torch.pi, 2 * torch.pi) - torch.pi
        assert float(yaw_err.abs().max()) <= 1e-5
        assert float(np.abs(run["v"]).max()) > 0, "the robot drives"


def test_written_sequences_are_consistent(dataset):
    """The consistency bar on the files: 8-bit images, millimetre depth, poses.csv, mask.png."""
    cfg, paths = dataset
    spec = spec_from_config(cfg)
    lenses = {"f": spec.front, "b": spec.back}
    root = paths.gs_sim_root
    mask = _read_mask(root / "mask.png")
    checked = 0
    for name in (root / "splits" / "train.txt").read_text().split():
        seq = root / name
        poses = load_run(seq)["poses"]

        def view(i: int, seq: Path = seq, poses: np.ndarray = poses) -> View:
            return View(
                _read_rgb(seq / "images" / f"{i:06d}.png"),
                _read_depth(seq / "depth" / f"{i:06d}.png"),
                _read_mask(seq / "floor" / f"{i:06d}.png"),
                mask,
                poses[i],
            )

        a = view(2)
        for j in (3, 5):
            for lens in ("f", "b"):
                err = warp_errors(a, view(j), lenses, spec.rig, lens, lens)
                assert err["n_depth"] > 100
                assert err["depth_rel_median"] <= 0.01, err
                assert err["photometric"] <= 0.02, err
                checked += 1
    assert checked == 8


def test_kitti_layout_and_lidar_matches_images(dataset):
    cfg, paths = dataset
    spec = spec_from_config(cfg)
    root = paths.kitti_root
    date = root / spec.kitti.date
    cam = read_calib_file(date / "calib_cam_to_cam.txt")
    velo = read_calib_file(date / "calib_velo_to_cam.txt")
    text = (date / "calib_cam_to_cam.txt").read_text()
    assert text.startswith("calib_time: ") and "P_rect_02: " in text and "R_rect_00: " in text
    assert {"R", "T"} <= set(velo) and "calib_time: " in (date / "calib_velo_to_cam.txt").read_text()
    assert cam["S_rect_02"].tolist() == [spec.kitti.width, spec.kitti.height]
    # The standard velodyne -> image chain (monodepth2's generate_depth_map).
    velo2cam = np.vstack([np.hstack([velo["R"].reshape(3, 3), velo["T"][:, None]]), [0, 0, 0, 1]])
    rect = np.eye(4)
    rect[:3, :3] = cam["R_rect_00"].reshape(3, 3)
    P = cam["P_rect_02"].reshape(3, 4) @ rect @ velo2cam
    lines = {
        s: (root / "splits" / f"{s}_files.txt").read_text().splitlines() for s in ("train", "val", "test")
    }
    assert all(lines.values())
    drive, frame, side = lines["test"][0].split()
    assert side == "l"
    image = root / drive / "image_02" / "data" / f"{int(frame):010d}.png"
    assert cv2.imread(str(image)).shape == (spec.kitti.height, spec.kitti.width, 3)
    # Re-render the depth of that frame (the run is deterministic in the job's seed).
    job = next(j for j in make_jobs(spec) if j.kind == "kitti" and j.split == "test")
    scene = build_scene(spec, spec.kitti.domain, job.seed)
    run = plan_run(scene, spec.kitti.frames, spec.trajectory, job.seed)
    renderer = PinholeRenderer(kitti_rig(spec), spec.domains["real"].shading)
    from depth360.sim.materials import noise_tile

    _, depth = renderer.render(scene, tuple(run.poses[int(frame)]), noise_tile(23))
    pts = np.fromfile(
        root / drive / "velodyne_points" / "data" / f"{int(frame):010d}.bin", dtype=np.float32
    ).reshape(-1, 4)
    assert pts.shape[0] > 500 and 0 <= pts[:, 3].min() and pts[:, 3].max() <= 1
    pts = pts[pts[:, 0] >= 0]
    im = (P @ np.hstack([pts[:, :3], np.ones((len(pts), 1))]).T).T
    z = im[:, 2]
    u, v = im[:, 0] / z, im[:, 1] / z
    col, row = np.round(u).astype(int), np.round(v).astype(int)
    inside = (z > 0) & (col >= 0) & (col < spec.kitti.width) & (row >= 0) & (row < spec.kitti.height)
    assert inside.sum() > 30
    d_img = depth.numpy()[row[inside], col[inside]]
    rel = np.abs(d_img - z[inside]) / z[inside]
    assert np.median(rel) < 0.03


def test_same_seed_same_files_other_seed_other_files(tmp_path):
    small = {
        "domains.sim.scenes": {"train": 1, "val": 0, "test": 1},
        "domains.real.scenes": {"train": 1, "val": 1, "test": 0},
        "domains.real.frames": 3,
        "kitti.frames": 3,
    }
    generate(_tiny(**small), tmp_path / "a")
    generate(_tiny(**small), tmp_path / "b")
    generate(_tiny(seed=1, **small), tmp_path / "c")
    files_a = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file())
    files_b = sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*") if p.is_file())
    assert files_a == files_b and len(files_a) > 30
    _, mismatch, errors = filecmp.cmpfiles(
        tmp_path / "a", tmp_path / "b", [str(f) for f in files_a], shallow=False
    )
    assert not mismatch and not errors
    img = "gs/train_000/images/000000.jpg"
    assert not filecmp.cmp(tmp_path / "a" / img, tmp_path / "c" / img, shallow=False)
    vel = "gs/train_000/velocities.csv"
    assert (tmp_path / "a" / vel).read_text() != (tmp_path / "c" / vel).read_text()


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"camera.front.fov_deg": 400.0}, "camera.front.fov_deg"),
        ({"camera.back.family": "fisheye"}, "camera.back.family"),
        ({"camera.front.circle_radius": -1.0}, "camera.front.circle_radius"),
        ({"camera.front.family": "orthographic", "camera.front.fov_deg": 200.0}, "camera.front.fov_deg"),
        ({"trajectory.robot_radius": 0.7}, "trajectory.robot_radius"),
        ({"trajectory.fps": 0.0}, "trajectory.fps"),
        ({"image.lens_size": 3}, "image.lens_size"),
        ({"domains.real.reflection": 1.5}, "domains.real.reflection"),
        ({"workers": 999}, "workers"),
        ({"scene.colour": 1}, "scene.colour"),
        ({"domains.sim.scenes": {"train": 1, "holdout": 2}}, "domains.sim.scenes.holdout"),
    ],
)
def test_bad_config_fails_before_rendering(tmp_path, overrides, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        generate(_tiny(**overrides), tmp_path / "out")
    assert not (tmp_path / "out").exists(), "nothing may be written"


def test_npy_depth_pairs(tmp_path):
    cfg = _tiny(
        **{"domains.sim.depth_format": "npy_m", "domains.real.scenes": {"train": 0, "val": 0, "test": 0}}
    )
    cfg.kitti.enabled = False
    paths = generate(cfg, tmp_path / "npy")
    assert yaml.safe_load((paths.pairs_root / "dataset.yaml").read_text())["depth_format"] == "npy_m"
    depth = np.load(paths.pairs_root / "train_000" / "depth" / "000000.npy")
    assert depth.dtype == np.float32 and depth.shape == (32, 64) and depth.max() > 0.5
    assert (paths.gs_root / "splits" / "train.txt").read_text() == ""


def test_auto_workers_render_a_small_dataset_in_one_process(monkeypatch):
    """Spawned workers each import torch first: ``workers: auto`` keeps the tiny preset in this process,
    spreads a full preset over the cores (at most one process per job), and an explicit count is kept."""
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    tiny = spec_from_config(compose("tiny"))
    assert tiny.auto_workers and rendered_mpix(tiny, make_jobs(tiny)) < 1
    assert process_count(tiny, make_jobs(tiny)) == 1
    explicit = spec_from_config(compose("tiny", {"workers": 3}))
    assert not explicit.auto_workers and process_count(explicit, make_jobs(explicit)) == 3
    full = spec_from_config(compose("default"))
    assert rendered_mpix(full, make_jobs(full)) > 100 and process_count(full, make_jobs(full)) == 4
    four = spec_from_config(compose("default", {"workers": 4}))
    assert process_count(four, make_jobs(four)[:2]) == 2


def test_the_simulator_does_not_import_lightning():
    """Its CLI and every rendering worker import ``depth360.sim``: Lightning (for the data modules) would
    add seconds to each; the data package's names still resolve on first use."""
    probe = (
        "import sys, depth360.sim; assert 'lightning' not in sys.modules, 'lightning imported'; "
        "import depth360.data as d; assert set(d.__all__) == set(d._EXPORTS), d.__all__; "
        "print([getattr(d, n).__name__ for n in d.__all__])"
    )
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    res = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "KittiDataModule" in res.stdout and "DataError" in res.stdout


def test_unknown_preset():
    with pytest.raises(ValueError, match="preset: expected one of .*default.*tiny"):
        compose("nope")


def test_wide_lens_is_allowed():
    spec = spec_from_config(_tiny(**{"camera.front.fov_deg": 220.0}))
    assert spec.front.fov_deg == 220.0


def test_output_folder_guards(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="out: .*not empty"):
        generate(_tiny(), foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    other = tmp_path / "other"
    other.mkdir()
    (other / MARKER).write_text(
        json.dumps({"status": "complete", "config_hash": "0" * 64, "preset": "default"})
    )
    with pytest.raises(ValueError, match="another config"):
        generate(_tiny(), other)


def test_ensure_builtin_caches(tmp_path):
    kw = {"workers": 1, "progress": False}
    small = {"domains.real.frames": 2, "domains.sim.frames": 2, "kitti.enabled": False}
    paths = ensure_builtin("tiny", tmp_path, **kw, **small)
    assert paths.root.parent == tmp_path and paths.root.name.startswith("sim-tiny-")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([paths.root.name, paths.root.name + ".lock"])
    assert builtin_root("tiny", tmp_path, **kw, **small) == paths.root
    assert builtin_root("tiny", tmp_path, workers=1) == tmp_path / "sim-tiny"
    marker = json.loads((paths.root / MARKER).read_text())
    assert marker["status"] == "complete" and marker["preset"] == "tiny"
    stamp = (paths.gs_root / "mask.png").stat().st_mtime_ns
    again = ensure_builtin("tiny", tmp_path, **kw, **small)
    assert again == paths and (paths.gs_root / "mask.png").stat().st_mtime_ns == stamp, (
        "reused, not regenerated"
    )
    # An interrupted generation of the same config is redone.
    marker["status"] = "incomplete"
    (paths.root / MARKER).write_text(json.dumps(marker))
    (paths.gs_root / "train_000" / "images" / "000001.jpg").unlink()
    ensure_builtin("tiny", tmp_path, **kw, **small)
    assert (paths.gs_root / "train_000" / "images" / "000001.jpg").is_file()
    assert json.loads((paths.root / MARKER).read_text())["status"] == "complete"
    # The env var picks the cache folder.
    env = dict(os.environ, DEPTH360_CACHE=str(tmp_path / "env"))
    code = (
        "from depth360.sim import ensure_builtin; "
        f"p = ensure_builtin('tiny', workers=1, progress=False, **{small!r}); print(p.root)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**env, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip().startswith(str(tmp_path / "env"))


def test_cli(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    args = [
        sys.executable,
        "-m",
        "depth360.sim",
        "preset=tiny",
        f"out={tmp_path / 'cli'}",
        "workers=1",
        "domains.real.frames=2",
        "domains.sim.frames=2",
        "kitti.enabled=false",
    ]
    res = subprocess.run(args, env=env, capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "cli" / "gs" / "dataset.yaml").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cli"], "hydra leaves no outputs/ behind"
    bad = subprocess.run(args[:3] + ["preset=nope"], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode != 0 and "preset" in bad.stderr
    bad = subprocess.run(args + ["scene.nope=1"], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode != 0 and "nope" in bad.stderr
