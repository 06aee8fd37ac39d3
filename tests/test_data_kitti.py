"""KITTI raw: calibration, GT depth from the velodyne, the batch contract, the Eigen metric path."""

from __future__ import annotations

import re
import shutil

import cv2
import lightning as L
import numpy as np
import pytest
import torch
from helpers_kitti import DAYS, DRIVES, N_FRAMES, write_kitti_raw, write_lines

from depth360.cameras import pixels_to_normalised_K
from depth360.data.calib import CalibFile, read_kitti_raw_calib
from depth360.data.io import DataError
from depth360.data.kitti import (
    MONODEPTH2_K,
    KittiDataModule,
    KittiDepthEvalDataset,
    KittiRaw,
    export_gt,
    main,
    read_split_file,
)
from depth360.module import Depth360Module

LENS = (64, 128)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: these tiny CPU runs gain nothing from two, and oversubscribed cores
    (parallel test runs) make OpenMP's spinning threads many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    root = write_kitti_raw(tmp_path_factory.mktemp("kitti") / "raw")
    export_gt(root, root / "splits" / "eigen", progress=False)
    return root


def datamodule(root, **kw):
    args = dict(lens_size=LENS, batch_size=2, eval_batch_size=4, num_workers=0, flip_prob=0.0)
    args.update(kw)
    return KittiDataModule(
        str(root), str(root / "splits" / "eigen_zhou"), str(root / "splits" / "eigen"), **args
    )


# ----------------------------------------------------------------------------------- GT depth
def _parse(path):
    out = {}
    for line in path.read_text().splitlines():
        key, value = line.split(":", 1)
        try:
            out[key] = np.array([float(v) for v in value.split()])
        except ValueError:
            pass
    return out


def reference_depth(day_dir, velo_file, cam=2, vel_depth=True):
    """monodepth2's ``generate_depth_map`` (the procedure behind the published Eigen ``gt_depths.npz``)
    written out point by point: velo -> cam -> rect -> P_rect, rounded, one-based minus one; every
    point written in order, then each ``sub2ind`` group (``row * (W - 1) + col - 1``, which merges a
    row's last pixel with the next row's first) gets its minimum at its first point's pixel."""
    cc, vc = _parse(day_dir / "calib_cam_to_cam.txt"), _parse(day_dir / "calib_velo_to_cam.txt")
    width, height = (int(v) for v in cc[f"S_rect_0{cam}"])
    R, T = vc["R"].reshape(3, 3), vc["T"]
    R_rect, P = cc["R_rect_00"].reshape(3, 3), cc[f"P_rect_0{cam}"].reshape(3, 4)
    depth = np.zeros((height, width))
    groups: dict[int, list[tuple[int, int, float]]] = {}
    for x, y, z, _ in np.fromfile(velo_file, dtype=np.float32).reshape(-1, 4).tolist():
        if x < 0:  # behind the scanner
            continue
        rect = R_rect @ (R @ np.array([x, y, z]) + T)
        u, v, d = P @ np.append(rect, 1.0)
        col, row = round(u / d) - 1, round(v / d) - 1  # MATLAB's one-based pixels
        if 0 <= col < width and 0 <= row < height:
            value = x if vel_depth else d
            depth[row, col] = value
            groups.setdefault(row * (width - 1) + col - 1, []).append((row, col, value))
    for pts in groups.values():
        if len(pts) > 1:
            depth[pts[0][0], pts[0][1]] = min(p[2] for p in pts)
    depth[depth < 0] = 0
    return depth.astype(np.float32), max(len(p) for p in groups.values())


def test_gt_depths_equal_an_independent_projection(kitti):
    entries = read_split_file(kitti / "splits" / "eigen" / "test_files.txt")
    with np.load(kitti / "splits" / "eigen" / "gt_depths.npz") as npz:
        assert [str(f) for f in npz["files"]] == [f"{e.folder} {e.frame} {e.side}" for e in entries]
        assert str(npz["kind"]) == "velodyne_x"
        most = 0
        for i, e in enumerate(entries):
            day = kitti / e.folder.split("/")[0]
            ref, dupes = reference_depth(
                day, kitti / e.folder / "velodyne_points" / "data" / f"{e.frame:010d}.bin"
            )
            most = max(most, dupes)
            got = npz[f"depth_{i:05d}"]
            assert got.dtype == np.float32 and got.shape == DAYS[e.folder.split("/")[0]]
            assert np.array_equal(got, ref), f"item {i}: {np.abs(got - ref).max()}"
            assert (got > 80).any() and (got > 0).mean() > 0.05  # the scene exercises the 80 m cap
    assert most >= 2  # several points per pixel happened: "nearest wins" was exercised


def write_full_size_day(root, n_frames=3, n_points=120_000, seed=7):
    """A KITTI raw day at the real 1242x375 size with KITTI's real 2011_09_26 calibration, and scans of
    about the real density (points over the camera's view at 5-80 m, a ground plane)."""
    from helpers_kitti import (
        FULL_SIZE,
        P_RECT,
        R_RECT_00,
        VELO_R,
        VELO_T,
        calib_velo_to_cam_text,
        fmt,
    )

    day = root / "2011_09_26"
    drive = day / "2011_09_26_drive_0002_sync"
    h, w = FULL_SIZE
    lines = []
    for c in (2, 3):
        lines += [f"S_rect_0{c}: {fmt([w, h])}", f"P_rect_0{c}: {fmt(P_RECT[c])}"]
    lines.append(f"R_rect_00: {fmt(R_RECT_00)}")
    day.mkdir(parents=True)
    (day / "calib_cam_to_cam.txt").write_text("\n".join(lines) + "\n")
    (day / "calib_velo_to_cam.txt").write_text(calib_velo_to_cam_text())
    assert np.asarray(VELO_R).size == 9 and np.asarray(VELO_T).size == 3
    rng = np.random.default_rng(seed)
    (drive / "image_02" / "data").mkdir(parents=True)
    (drive / "velodyne_points" / "data").mkdir(parents=True)
    for i in range(n_frames):
        cv2.imwrite(str(drive / "image_02" / "data" / f"{i:010d}.png"), np.zeros((8, 8, 3), np.uint8))
        x = rng.uniform(-10, 80, n_points)
        y = x * rng.uniform(-0.8, 0.8, n_points)
        z = np.where(rng.random(n_points) < 0.5, -1.73, -1.73 + rng.uniform(0, 3, n_points))
        pts = np.stack([x, y, z, rng.random(n_points)], 1).astype(np.float32)
        pts.tofile(drive / "velodyne_points" / "data" / f"{i:010d}.bin")
    write_lines(
        root / "splits" / "eigen" / "test_files.txt",
        [f"2011_09_26/{drive.name} {i} l" for i in range(n_frames)],
    )
    return root


def test_export_gt_reproduces_the_published_procedure_at_kittis_real_calibration(tmp_path):
    """Bar: the default export equals monodepth2's ``generate_depth_map(..., 2, vel_depth=True)`` on a
    tree with KITTI's real calibration (max abs difference < 1e-3 m, the same valid pixels); the
    camera-Z variant (``--camera-z``) differs from it by the scanner-to-camera offset."""
    root = write_full_size_day(tmp_path / "raw")
    published = export_gt(root, root / "splits" / "eigen", tmp_path / "published.npz", progress=False)
    camz = export_gt(root, root / "splits" / "eigen", tmp_path / "camz.npz", progress=False, vel_depth=False)
    entries = read_split_file(root / "splits" / "eigen" / "test_files.txt")
    with np.load(published) as a, np.load(camz) as b:
        assert str(a["kind"]) == "velodyne_x" and str(b["kind"]) == "camera_z"
        most = 0
        for i, e in enumerate(entries):
            velo = root / e.folder / "velodyne_points" / "data" / f"{e.frame:010d}.bin"
            ref, dupes = reference_depth(root / "2011_09_26", velo)
            most = max(most, dupes)
            got, z = a[f"depth_{i:05d}"], b[f"depth_{i:05d}"]
            assert got.shape == (375, 1242)
            assert np.array_equal(got > 0, ref > 0)  # the same valid pixels
            assert np.abs(got - ref).max() < 1e-3
            assert (got > 0).sum() > 10_000
            valid = got > 0
            offset = got[valid] - z[valid]  # velodyne x - camera Z: the 0.27 m lever arm
            assert 0.2 < np.median(offset) < 0.35, np.median(offset)
        assert most >= 2  # pixels with several points: the minimum was exercised


def test_export_gt_eigen_benchmark_reads_the_annotated_maps(kitti, tmp_path):
    """``eigen_benchmark`` (improved GT): the annotated ``proj_depth`` maps, metres x 256, as monodepth2."""
    raw = KittiRaw(kitti)
    entries = read_split_file(kitti / "splits" / "eigen" / "test_files.txt")
    split = tmp_path / "eigen_benchmark"
    write_lines(split / "test_files.txt", [f"{e.folder} {e.frame} {e.side}" for e in entries])
    maps = []
    rng = np.random.default_rng(3)
    for e in entries:
        h, w = raw.image_size(e)
        png = (rng.random((h, w)) < 0.3) * rng.integers(256, 80 * 256, (h, w))
        path = raw.proj_depth_path(e)
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), png.astype(np.uint16))
        maps.append(png / 256.0)
    out = export_gt(kitti, split, progress=False)  # auto: the split's name picks proj_depth
    assert out == split / "gt_depths.npz"
    with np.load(out) as npz:
        assert str(npz["kind"]) == "proj_depth"
        for i, ref in enumerate(maps):
            np.testing.assert_allclose(npz[f"depth_{i:05d}"], ref, atol=1e-6)
    raw.proj_depth_path(entries[1]).unlink()
    with pytest.raises(DataError, match=r"annotated GT depth is missing: .*proj_depth/groundtruth/image_02"):
        export_gt(kitti, split, tmp_path / "x.npz", progress=False)


def test_simulator_calibration_files_read_and_project(tmp_path):
    """The simulator's KITTI writer (depth360.sim.kitti) produces files this reader understands."""
    from depth360.sim.kitti import KittiRig, write_calib

    rig = KittiRig(width=96, height=32)
    write_calib(tmp_path / "2011_09_26", rig)
    calib = read_kitti_raw_calib(tmp_path / "2011_09_26")
    assert calib.image_size(2) == (32, 96)
    np.testing.assert_allclose(calib.K(2), rig.K, rtol=1e-6)
    # A velodyne point 10 m ahead of cam2 lands on cam2's principal point at Z = 10 m.
    R, T = rig.velo_to_cam0()
    p_cam2 = np.array([0.0, 0.0, 10.0])
    p_cam0 = p_cam2 - (calib.P_rect[2][:, 3] / rig.K[0, 0]) * [1, 0, 0]
    p_velo = R.T @ (p_cam0 - T)
    uvw = calib.P_velo_to_image(2) @ np.append(p_velo, 1.0)
    np.testing.assert_allclose(uvw[:2] / uvw[2], rig.K[:2, 2], atol=1e-3)
    np.testing.assert_allclose(uvw[2], 10.0, atol=1e-3)


@pytest.mark.slow
def test_simulator_kitti_export_goes_through_the_loaders(sim_cache):
    """The simulator's KITTI-raw-style drives (depth360.sim, preset tiny): GT export, training items,
    the test set and its true camera, with the sim's single split folder as split and test split."""
    from depth360.sim import ensure_builtin
    from depth360.sim.kitti import KittiRig

    root = ensure_builtin("tiny", cache_dir=sim_cache, progress=False).kitti_root
    gt = sim_cache / "sim_kitti_gt_depths.npz"  # not inside the shared cache's dataset folder
    export_gt(root, root / "splits", gt, progress=False)
    dm = KittiDataModule(
        str(root),
        str(root / "splits"),
        str(root / "splits"),
        str(gt),
        lens_size=LENS,
        batch_size=2,
        num_workers=0,
    )
    dm.setup()
    batch = next(iter(dm.train_dataloader()))["real"]
    assert batch["target"].shape == (2, 1, 3, *LENS) and batch["sources"].shape == (2, 2, 1, 3, *LENS)
    test = next(iter(dm.test_dataloader()[0]))
    h, w = test["depth"].shape[-2:]
    assert ((test["depth"] > 0).float().mean() > 0.05) and float(test["depth"].max()) < 120
    rig = KittiRig(width=int(w), height=int(h))  # the sim's K: monodepth2's, in its pixel convention
    lens = dm.test_cameras()[0]["lenses"]["front"]["lens"]
    assert (lens["fx"], lens["fy"]) == pytest.approx((2 * rig.K[0, 0] / w, 2 * rig.K[1, 1] / h))


def test_export_gt_cli(kitti, tmp_path, capsys):
    out = tmp_path / "gt.npz"
    assert (
        main(
            [
                "export_gt",
                "--root",
                str(kitti),
                "--split",
                str(kitti / "splits" / "eigen"),
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    assert "5 GT depth maps" in capsys.readouterr().out
    with np.load(out) as a, np.load(kitti / "splits" / "eigen" / "gt_depths.npz") as b:
        assert all(np.array_equal(a[k], b[k]) for k in b.files)
    assert (
        main(["export_gt", "--root", str(tmp_path / "nowhere"), "--split", str(kitti / "splits" / "eigen")])
        == 1
    )
    assert "KITTI raw root does not exist" in capsys.readouterr().err


# ----------------------------------------------------------------------------------- training items
def test_training_batch_contract_and_sources(kitti):
    dm = datamodule(kitti)
    dm.setup("fit")
    ds = dm.train_set
    assert len(ds) == 2 * 2 * (N_FRAMES - 2)  # 2 drives x 2 sides x targets with both neighbours
    batch = next(iter(dm.train_dataloader()))["real"]
    assert batch["target"].shape == (2, 1, 3, *LENS) and batch["target"].dtype == torch.float32
    assert batch["sources"].shape == (2, 2, 1, 3, *LENS)
    assert (
        batch["mask"].shape == (2, 1, 1, *LENS) and batch["mask"].dtype == torch.bool and batch["mask"].all()
    )
    assert batch["source_offsets"].tolist() == [[-1, 1], [-1, 1]]
    assert batch["flipped"].dtype == torch.bool and batch["skipped"].tolist() == [0, 0]
    assert 0 <= float(batch["target"].min()) and float(batch["target"].max()) <= 1
    assert not {"T_ref", "footprint_poses"} & set(batch)
    # Item 0 is line 1 of train_files.txt: frame 1 of the first drive, left camera.
    item = ds[0]
    folder = kitti / "2011_09_26" / DRIVES["2011_09_26"] / "image_02" / "data"
    for k, img in ((0, item["target"][0]), (-1, item["sources"][0, 0]), (1, item["sources"][1, 0])):
        ref = (
            cv2.cvtColor(cv2.imread(str(folder / f"{1 + k:010d}.png")), cv2.COLOR_BGR2RGB).astype(np.float32)
            / 255
        )
        ref = cv2.resize(ref, LENS[::-1], interpolation=cv2.INTER_AREA)
        np.testing.assert_allclose(img.permute(1, 2, 0).numpy(), ref, atol=1e-6)
    assert item["intrinsics"][0].tolist() == pytest.approx(MONODEPTH2_K)


def test_flip_mirrors_every_image_and_calib_intrinsics(kitti):
    plain = datamodule(kitti, intrinsics="calib").build_train()
    flipped = datamodule(kitti, flip_prob=1.0).build_train()
    a, b = plain[3], flipped[3]
    assert bool(b["flipped"]) and not bool(a["flipped"])
    for key in ("target", "sources", "mask"):
        assert torch.equal(torch.flip(a[key], dims=[-1]), b[key])
    # `calib` intrinsics: the day's P_rect_02 in normalised units (unflipped: the module mirrors cx).
    calib = read_kitti_raw_calib(kitti / "2011_09_26")
    expected = pixels_to_normalised_K(calib.K(2), *DAYS["2011_09_26"])
    np.testing.assert_allclose(a["intrinsics"][0].numpy(), expected, rtol=1e-6)


def test_right_camera_uses_image_03(kitti):
    ds = datamodule(kitti).build_train()
    assert ds.samples[1].target.parent.parent.name == "image_03"  # line 2 of the split is side 'r'


# ----------------------------------------------------------------------------------- evaluation
def garg_reference(h, w):
    mask = np.zeros((h, w), dtype=bool)
    t, b, l, r = int(0.40810811 * h), int(0.99189189 * h), int(0.03594771 * w), int(0.96405229 * w)
    mask[t:b, l:r] = True
    return mask


def test_eval_items_full_size_gt_garg_crop_and_size_groups(kitti):
    dm = datamodule(kitti)
    dm.setup("test")
    assert dm.test_names() == ["kitti"] and dm.test_kinds() == ["depth"]
    lens = dm.test_cameras()[0]["lenses"]["front"]["lens"]
    assert lens["family"] == "pinhole" and lens["fx"] == pytest.approx(2 * 721.5377 / 1242, rel=2e-2)
    sizes = []
    with np.load(kitti / "splits" / "eigen" / "gt_depths.npz") as npz:
        seen = 0
        for batch in dm.test_dataloader()[0]:
            h, w = batch["depth"].shape[-2:]
            sizes.append((h, w))
            n = batch["depth"].shape[0]
            assert batch["target"].shape == (n, 1, 3, *LENS)
            assert batch["mask"].shape == batch["eval_mask"].shape == (n, 1, 1, h, w) and batch["mask"].all()
            assert torch.equal(batch["eval_mask"][0, 0, 0], torch.from_numpy(garg_reference(h, w)))
            for j in range(n):
                np.testing.assert_array_equal(batch["depth"][j, 0, 0].numpy(), npz[f"depth_{seen + j:05d}"])
            seen += n
    assert sorted(sizes) == sorted(DAYS.values())  # one batch per GT size (eval_batch_size 4 > 3)
    dm.setup("validate")
    batches = list(dm.val_dataloader()[0])
    assert dm.val_names() == ["kitti"] and sum(b["depth"].shape[0] for b in batches) == 3
    assert all((b["depth"] > 0).any() for b in batches)  # velodyne GT projected on the fly


def reference_errors(pred, gt, median=np.median):
    """monodepth2's evaluate_depth for one image: Garg crop, 1e-3 < gt < 80, median scaling, clamp."""
    h, w = gt.shape
    mask = (gt > 1e-3) & (gt < 80) & garg_reference(h, w)
    pred, gt = pred[mask], gt[mask]
    pred = np.clip(pred * median(gt) / median(pred), 1e-3, 80)
    thresh = np.maximum(gt / pred, pred / gt)
    return {
        "abs_rel": np.mean(np.abs(gt - pred) / gt),
        "sq_rel": np.mean((gt - pred) ** 2 / gt),
        "rmse": np.sqrt(np.mean((gt - pred) ** 2)),
        "a1": np.mean(thresh < 1.25),
    }


@pytest.fixture(scope="module")
def tested(kitti):
    """trainer.test of an untrained pinhole model on the tree, and each test image's prediction."""
    torch.manual_seed(0)
    model = Depth360Module(
        lens_size=LENS,
        n_lenses=1,
        max_depth=100.0,
        camera={"model": "pinhole", "pinhole": list(MONODEPTH2_K)},
        evaluation={"min_depth": 1e-3, "max_depth": 80.0},
    )
    trainer = L.Trainer(
        accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False
    )
    dm = datamodule(kitti)
    trainer.test(model, datamodule=dm, verbose=False)
    ds = dm.test_sets[0].dataset
    model.eval()
    images = []
    with torch.no_grad():
        for i in range(len(ds)):
            item = ds[i]
            depth, _ = model.predict_eval(item["target"].unsqueeze(0))
            gt = item["depth"][0, 0].numpy().astype(np.float64)
            # Evaluated at the GT size: the disparity resized bilinearly, as monodepth2.
            disp = cv2.resize(1.0 / depth[0, 0, 0].numpy(), gt.shape[::-1], interpolation=cv2.INTER_LINEAR)
            images.append((1.0 / disp.astype(np.float64), gt))
    return model.test_results, images


def check_protocol(tested, median):
    got, images = tested
    rows = [reference_errors(pred, gt, median) for pred, gt in images]
    for key in ("abs_rel", "sq_rel", "rmse", "a1"):
        assert got[f"test/kitti/{key}_ms"] == pytest.approx(
            np.mean([r[key] for r in rows]), rel=1e-5, abs=1e-7
        )


def test_test_metrics_follow_the_eigen_protocol(tested):
    """trainer.test on the generated tree equals a separate evaluation: Garg crop, 80 m cap, per-image
    median scaling with numpy's median (monodepth2's evaluate_depth)."""
    check_protocol(tested, np.median)
    assert tested[0]["test/kitti/abs_rel"] != pytest.approx(tested[0]["test/kitti/abs_rel_ms"])


# ----------------------------------------------------------------------------------- bad input
@pytest.fixture()
def broken(kitti, tmp_path):
    root = tmp_path / "raw"
    shutil.copytree(kitti, root)
    return root


def test_split_naming_a_missing_frame(broken):
    path = broken / "splits" / "eigen_zhou" / "train_files.txt"
    lines = path.read_text().splitlines()
    lines[2] = f"2011_09_26/{DRIVES['2011_09_26']} 40 l"
    write_lines(path, lines)
    with pytest.raises(DataError, match=r"train_files.txt, line 3: frame is missing: .*0000000040.png"):
        datamodule(broken).setup("fit")
    lines[2] = f"2011_09_26/{DRIVES['2011_09_26']} {N_FRAMES - 1} l"  # no +1 source
    write_lines(path, lines)
    with pytest.raises(DataError, match=r"line 3: frame \+1 \(a source of this target\) is missing"):
        datamodule(broken).setup("fit")
    lines[2] = "2011_09_26/2011_09_26_drive_0099_sync 2 l"
    write_lines(path, lines)
    with pytest.raises(DataError, match=r"line 3: drive folder .*drive_0099_sync is missing"):
        datamodule(broken).setup("fit")
    lines[2] = "2011_09_26/x 2 up"
    write_lines(path, lines)
    with pytest.raises(DataError, match=r"line 3: side 'up'"):
        datamodule(broken).setup("fit")


def test_image_of_the_wrong_size(broken):
    folder = broken / "2011_09_28" / DRIVES["2011_09_28"] / "image_02" / "data"
    n_all = len(datamodule(broken).build_train())
    cv2.imwrite(str(folder / f"{2:010d}.png"), np.zeros((40, 130, 3), np.uint8))
    # Caught at setup (not when first loaded): every sample reading frame 2 - as target or source -
    # in one error, each with the split line that lists it.
    with pytest.raises(DataError) as info:
        datamodule(broken).build_train()
    msg = str(info.value)
    assert "3 problems found at setup" in msg
    bad = rf"{folder / '0000000002.png'}: wrong image size 130x40, expected 122x37 \(W x H\)"
    assert len(re.findall(rf"{bad} \(listed in .*train_files.txt, line \d+\)", msg)) == 3
    # skip mode drops those samples and lists each
    skipping = datamodule(broken, on_error="skip").build_train()
    assert len(skipping) == n_all - 3 and len(skipping.skipped) == 3
    assert all(folder / f"{2:010d}.png" not in (s.target, *s.sources) for s in skipping.samples)
    assert skipping[0]["target"].shape == (1, 3, *LENS)


def test_calib_file_with_a_missing_key(broken):
    path = broken / "2011_09_28" / "calib_cam_to_cam.txt"
    path.write_text(
        "".join(f"{ln}\n" for ln in path.read_text().splitlines() if not ln.startswith("P_rect_02"))
    )
    with pytest.raises(
        DataError,
        match=r"train_files.txt, line \d+: .*2011_09_28/calib_cam_to_cam.txt: missing key 'P_rect_02'",
    ):
        datamodule(broken).setup("fit")
    velo = broken / "2011_09_26" / "calib_velo_to_cam.txt"
    velo.write_text(velo.read_text().replace("T: ", "T: 1.0 "))
    with pytest.raises(DataError, match=r"calib_velo_to_cam.txt, line 3: key 'T' has 4 numbers, expected 3"):
        read_kitti_raw_calib(broken / "2011_09_26")
    bad = broken / "bad.txt"
    bad.write_text("R_rect_00: 1 0 0\nno colon here\n")
    with pytest.raises(DataError, match=r"bad.txt, line 2: expected 'key: values'"):
        CalibFile(bad)


def test_gt_file_missing_or_for_another_split(broken):
    npz = broken / "splits" / "eigen" / "gt_depths.npz"
    npz.unlink()
    with pytest.raises(
        DataError, match=r"gt_depths.npz: missing GT depth file .*python -m depth360.data.kitti export_gt"
    ):
        datamodule(broken).setup("test")
    export_gt(broken, broken / "splits" / "eigen", progress=False)
    split = broken / "splits" / "eigen" / "test_files.txt"
    write_lines(split, split.read_text().splitlines()[:-1])
    with pytest.raises(DataError, match=r"exported for another split: 5 frames vs 4"):
        datamodule(broken).setup("test")


def test_missing_root_and_velodyne(broken, tmp_path):
    with pytest.raises(
        DataError, match=r"KITTI raw root does not exist; expected <root>/<date>/calib_cam_to_cam.txt"
    ):
        KittiRaw(tmp_path / "none")
    (broken / "2011_09_26" / DRIVES["2011_09_26"] / "velodyne_points" / "data" / f"{4:010d}.bin").unlink()
    entries = read_split_file(broken / "splits" / "eigen_zhou" / "val_files.txt")
    with pytest.raises(DataError, match=r"val_files.txt, line 3: velodyne scan is missing"):
        KittiDepthEvalDataset(KittiRaw(broken), entries, LENS)
