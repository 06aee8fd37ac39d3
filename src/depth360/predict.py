"""``python -m depth360.predict ckpt=<file> input=<image | folder | video> out=<folder>``: depth, 360 point
clouds and the learned camera of a checkpoint.

For every frame (a spherical image, front | back, of the model's aspect ratio; any size: the network
sees it resampled to its lens size as the data loaders do, and every output is at the input's size) it
writes

* ``depth/<name>.npy``: Z-depth of each lens in metres, float32 ``(H, L W)`` in the input's layout, NaN
  where there is no prediction (outside the mask and the camera model's view) with ``nan_invalid``;
* ``mask/<name>.png``: 255 where the depth is a prediction, 0 where it is not (the same pixels);
* ``depth/<name>.png``: the log range (distance along each pixel's ray), near bright, between the
  image's 2nd and 98th percentiles; ``vis/<name>.png``: the input and that image side by side;
  ``depth.mp4`` of those frames for a video input;
* ``points/<name>.ply``: the 360-degree point cloud in the robot frame (REP-103: x forward, y left,
  z up, origin on the floor under the base centre), front and back fused: each lens's pixels
  back-projected with its predicted camera and moved into the robot frame with the rig's inverse
  ``T_rf`` / ``T_rb``; masked and out-of-view pixels dropped; coloured with the input;
* with ``write.rerun=true``, ``recording.rrd`` (:class:`RerunLog`): images, depth, point clouds and the
  pose network's trajectory on a ``frame`` timeline, for ``rerun recording.rrd``;

and once per run

* ``camera.json``: the learned camera, the mean over the frames (as the test metrics average it): per
  lens its axisymmetric parameters ``b, h, r, o`` and the OpenCV fisheye export
  (:func:`depth360.cameras.to_opencv_fisheye`: ``K``, ``D``, the fit's max ray-angle error) in pixels
  of the input's lens images, and ``opencv_check``: what ``cv2.fisheye.undistortPoints`` with that
  export really gives against the model's rays; ``camera_opencv.yaml``, the same ``K``/``D`` as
  ``cv2.FileStorage``; for a learned axisymmetric lens ``camchain_<model>.yaml``, Kalibr camchains of
  the double-sphere (``ds``), EUCM, Mei (``omni``) and equidistant models fitted to it, each camera with
  the fit's ray-angle error against the learned lens (``write.kalibr``);
* ``summary.json``: frames written, frames skipped with the reason, the mask used.

The mask M comes from ``mask=`` (a spherical 8-bit mask, 255 = valid) or, by default, the training
run's dataset (``mask.png`` of its GS root, of its simulator-pairs root or of the built-in data).
Folders and videos show a progress bar; a frame that cannot be read (or has the wrong aspect ratio) is
reported and skipped, and the count is printed at the end; a single image that cannot be used is an
error.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import hydra
import numpy as np
import torch
import yaml
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from depth360.cameras import (
    PARAM_NAMES,
    AxisymmetricCamera,
    CameraModel,
    ParametricCamera,
    PinholeCamera,
    pixel_grid,
    to_opencv_fisheye,
)
from depth360.cameras.export import KALIBR_MODELS, fit_parametric, kalibr_camera
from depth360.cameras.lenses import normalised_to_pixel_K
from depth360.config import LENS_NAMES
from depth360.data.io import DataError, natural_key, read_image, read_mask
from depth360.geometry.rig import robot_frame_points
from depth360.geometry.transforms import invert_transform
from depth360.inference import (
    CONF_DIR,
    IMAGE_SUFFIXES,
    VIDEO_SUFFIXES,
    check_aspect,
    checkpoint_path,
    checkpoint_run_config,
    depth_at_size,
    lenses_to_spherical,
    load_model,
    mask_to_lenses,
    rgb_stack_to_uint8,
    spherical_to_lens_images,
    spherical_to_lenses,
)
from depth360.io_ply import write_ply
from depth360.module import Depth360Module

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------- inputs
@dataclass
class Frame:
    name: str
    image: np.ndarray | None  # (H, W, 3) float32 RGB in [0, 1]; None: unreadable
    error: str | None = None


def input_kind(path: Path) -> str:
    """``image``, ``folder`` or ``video`` (an error naming ``input`` otherwise)."""
    if path.is_dir():
        return "folder"
    if not path.exists():
        raise FileNotFoundError(f"input: no such image, folder or video: {path}")
    suffix = path.suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        return "image"
    if suffix in VIDEO_SUFFIXES:
        return "video"
    raise ValueError(
        f"input: {path} is neither an image ({', '.join(IMAGE_SUFFIXES)}) nor a video "
        f"({', '.join(VIDEO_SUFFIXES)}) nor a folder"
    )


def _bgr_to_rgb_float(frame: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def iter_frames(
    path: Path, kind: str, *, frame_step: int = 1, max_frames: int | None = None
) -> tuple[int | None, Iterator[Frame]]:
    """The number of frames (None if unknown) and the frames of an input; unreadable ones carry an error."""
    if frame_step < 1:
        raise ValueError(f"frame_step: expected >= 1, got {frame_step}")

    def limit(n: int | None) -> int | None:
        return n if max_frames is None or n is None else min(n, int(max_frames))

    if kind == "image":

        def one() -> Iterator[Frame]:
            yield Frame(path.stem, read_image(path))  # a single image: errors are fatal

        return 1, one()
    if kind == "folder":
        files = sorted(
            (p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
            key=lambda p: natural_key(p.name),
        )[::frame_step]
        if not files:
            raise DataError(f"input: {path} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        files = files[: limit(len(files))]
        stems = [p.stem for p in files]
        unique = len(set(stems)) == len(stems)

        def folder() -> Iterator[Frame]:
            for p in files:
                name = p.stem if unique else p.name.replace(".", "_")
                try:
                    yield Frame(name, read_image(p))
                except DataError as exc:
                    yield Frame(name, None, str(exc))

        return len(files), folder()
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"input: {path}: OpenCV cannot open this video")
    reported = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    total = limit(math.ceil(reported / frame_step)) if reported > 0 else limit(None)

    def video() -> Iterator[Frame]:
        index, emitted, failures = 0, 0, 0
        try:
            while max_frames is None or emitted < max_frames:
                if reported > 0 and index >= reported:
                    break
                ok = cap.grab()
                take = index % frame_step == 0
                name = f"{path.stem}_{index:06d}"
                index += 1
                if not ok:
                    # Past the end (unknown length), or a frame the decoder could not read.
                    if reported <= 0 or failures >= 25:
                        break
                    failures += 1
                    if take:
                        emitted += 1
                        yield Frame(name, None, f"{path}: frame {index - 1} could not be decoded")
                    continue
                failures = 0
                if not take:
                    continue
                ok, bgr = cap.retrieve()
                emitted += 1
                if not ok or bgr is None:
                    yield Frame(name, None, f"{path}: frame {index - 1} could not be decoded")
                else:
                    yield Frame(name, _bgr_to_rgb_float(bgr))
        finally:
            cap.release()

    return total, video()


# ---------------------------------------------------------------------------------------- the mask
def _builtin_mask(builtin: dict) -> Path | None:
    cfg = dict(builtin)
    preset = str(cfg.pop("preset", "default"))
    cache = cfg.pop("cache_dir", None)
    if cache is None:
        from depth360.sim.generate import default_cache_dir

        cache = default_cache_dir()
    folder = f"sim-{preset}"
    content = {k: v for k, v in cfg.items() if k.split(".")[0] not in ("workers", "threads", "progress")}
    if content:  # ensure_builtin's naming of a preset with content overrides
        from depth360.sim.config import compose, config_hash

        folder = f"sim-{preset}-{config_hash(compose(preset, content))[:10]}"
    root = Path(str(cache)).expanduser() / folder
    for sub in ("gs", "pairs"):
        if (root / sub / "mask.png").is_file():
            return root / sub / "mask.png"
    return None


def dataset_mask_path(run_cfg: DictConfig | None) -> Path | None:
    """``mask.png`` of the dataset a run trained on (GS root, simulator-pairs root or built-in data)."""
    if run_cfg is None or "data" not in run_cfg:
        return None
    data = OmegaConf.to_container(run_cfg.data, resolve=False)
    for key in ("real_root", "sim_root", "gs_root"):
        root = data.get(key)
        if isinstance(root, str) and "${" not in root and (Path(root) / "mask.png").is_file():
            return Path(root) / "mask.png"
    builtin = data.get("builtin")
    if isinstance(builtin, dict):
        try:
            builtin = OmegaConf.to_container(run_cfg.data.builtin, resolve=True)
            return _builtin_mask(builtin)
        except Exception as exc:  # an unresolvable cache path: no mask from the run
            log.warning("could not locate the built-in data's mask: %s", exc)
    return None


def load_mask(path: Path, model: Depth360Module, arg: str = "mask") -> np.ndarray:
    """A spherical mask file -> ``(H, W)`` bool (checked against the model's aspect ratio)."""
    if not path.is_file():
        raise FileNotFoundError(f"{arg}: no such mask file: {path}")
    mask = read_mask(path)
    check_aspect(mask.shape, model, f"{arg}: {path}")
    return mask


def video_fps(path: Path, frame_step: int) -> float:
    """Frame rate of the depth video of a video input: the input's rate over ``frame_step`` (10 when
    the container does not say)."""
    cap = cv2.VideoCapture(str(path))
    fps = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
    cap.release()
    return (fps if math.isfinite(fps) and fps > 0 else 10.0) / max(1, frame_step)


# ---------------------------------------------------------------------------------------- outputs
def colorize_range(
    rng: np.ndarray, valid: np.ndarray, percentiles: tuple[float, float] = (2.0, 98.0)
) -> np.ndarray:
    """``(H, W)`` range in metres -> ``(H, W, 3)`` uint8 RGB: log range between the image's own
    percentiles, near bright (magma), pixels without a prediction black.

    Log range, not inverse Z: Z falls to 0 at a fisheye's 90-degree rim, so an inverse-Z scale spends
    its whole range on the rim and the scene turns one colour. The per-image percentiles are
    monodepth2's way of showing any scene at full contrast.
    """
    lo_p, hi_p = float(percentiles[0]), float(percentiles[1])
    if not 0.0 <= lo_p < hi_p <= 100.0:
        raise ValueError(f"percentiles: expected 0 <= low < high <= 100, got {percentiles}")
    ok = valid & np.isfinite(rng) & (rng > 0)
    out = np.zeros((*rng.shape, 3), np.uint8)
    if not ok.any():
        return out
    log_r = np.log(np.where(ok, rng, 1.0))
    lo, hi = np.percentile(log_r[ok], [lo_p, hi_p])
    near = np.clip((hi - log_r) / max(float(hi - lo), 1e-6), 0.0, 1.0)
    bgr = cv2.applyColorMap((near * 255.0 + 0.5).astype(np.uint8), cv2.COLORMAP_MAGMA)
    out[ok] = bgr[..., ::-1][ok]
    return out


@dataclass
class CameraAccumulator:
    """Sum of the predicted cameras of a run (the mean is exported)."""

    n_lenses: int
    sums: list[dict[str, torch.Tensor]] = field(default_factory=list)
    count: int = 0
    kind: str | None = None

    def update(self, cameras: list[CameraModel]) -> None:
        if isinstance(cameras[0], AxisymmetricCamera):
            self.kind, keys = "axisymmetric", "bhro"
        elif isinstance(cameras[0], PinholeCamera):
            self.kind, keys = "pinhole", ("K",)
        elif isinstance(cameras[0], ParametricCamera):
            self.kind, keys = cameras[0].model, ("params",)
        else:
            self.kind = type(cameras[0]).__name__
            self.count += cameras[0].batch_size
            return
        rows = [{k: getattr(c, k).detach().to(torch.float64).sum(0).cpu() for k in keys} for c in cameras]
        if not self.sums:
            self.sums = rows
        else:
            self.sums = [{k: s[k] + r[k] for k in s} for s, r in zip(self.sums, rows)]
        self.count += cameras[0].batch_size

    def mean(self) -> list[dict[str, torch.Tensor]]:
        return [{k: v / max(self.count, 1) for k, v in s.items()} for s in self.sums]


def opencv_check(camera: AxisymmetricCamera, export: dict[str, Any]) -> dict[str, Any]:
    """What ``cv2.fisheye.undistortPoints`` really does with an export: the max angle between its rays and
    the model's over the lens's pixel centres (in view, below the export's angle range), and how many
    pixels it fails on (OpenCV returns -1e6 where its Newton iteration does not converge; it also clamps
    the distorted angle to 90 degrees, which :func:`to_opencv_fisheye`'s own error does not model)."""
    h, w = int(export["image_height"]), int(export["image_width"])
    rays, valid = camera.to(torch.float64).rays(h, w)
    rays = rays[0].reshape(3, -1).T
    rays = rays / rays.norm(dim=1, keepdim=True)
    theta = torch.acos(rays[:, 2].clamp(-1, 1))
    keep = (valid.reshape(-1) & (theta < math.radians(export["max_theta_deg"]))).numpy()
    uv = pixel_grid(h, w, dtype=torch.float64).reshape(-1, 2).numpy()[keep]
    px = ((uv + 1.0) * np.array([w / 2.0, h / 2.0]) - 0.5).reshape(-1, 1, 2)
    if not len(px):
        return {"max_error_deg": None, "pixels": 0, "failed_pixels": 0}
    und = cv2.fisheye.undistortPoints(px, np.asarray(export["K"]), np.asarray(export["D"]))[:, 0]
    failed = (und <= -1e5).any(axis=1)
    cv_rays = np.concatenate([und, np.ones((len(und), 1))], 1)
    cv_rays /= np.linalg.norm(cv_rays, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((cv_rays * rays.numpy()[keep]).sum(1), -1.0, 1.0)))[~failed]
    return {
        "max_error_deg": float(angle.max()) if len(angle) else None,
        "pixels": int(keep.sum()),
        "failed_pixels": int(failed.sum()),
    }


def camera_report(
    acc: CameraAccumulator,
    lens_px: tuple[int, int],
    names: tuple[str, ...],
    *,
    kalibr: bool = False,
    T_lenses: list[torch.Tensor] | None = None,
) -> dict[str, Any]:
    """The run's mean camera per lens and its OpenCV export in pixels of ``lens_px = (H, W)``.

    With ``kalibr`` an axisymmetric lens is also fitted with the double-sphere, EUCM and UCM models
    (:func:`~depth360.cameras.export.fit_parametric`) and ``report["kalibr"]`` holds one Kalibr camchain
    per model (``ds``, ``eucm``, ``omni``, ``equidistant``: the OpenCV fisheye export), each camera
    with its ray-angle error against the learned surface; ``T_lenses`` (robot frame -> each lens frame)
    gives the second camera's ``T_cn_cnm1``.
    """
    report: dict[str, Any] = {
        "camera_model": acc.kind,
        "frames": acc.count,
        "image_height": int(lens_px[0]),
        "image_width": int(lens_px[1]),
        "lenses": {},
    }
    for name, params in zip(names, acc.mean()):
        entry: dict[str, Any] = {}
        if acc.kind == "axisymmetric":
            cam = AxisymmetricCamera(*(params[k].unsqueeze(0) for k in "bhro"), validate=False)
            entry["axisymmetric"] = {k: params[k].tolist() for k in "bhro"}
            try:
                entry["opencv_fisheye"] = to_opencv_fisheye(cam, lens_px)[0].to_dict()
            except ValueError as exc:
                entry["opencv_fisheye"] = None
                entry["opencv_error"] = str(exc)
            else:
                check = opencv_check(cam, entry["opencv_fisheye"])
                entry["opencv_check"] = check
                reported = entry["opencv_fisheye"]["max_error_deg"]
                if check["failed_pixels"] or (check["max_error_deg"] or 0.0) > max(0.1, 2.0 * reported):
                    log.warning(
                        "%s lens: cv2.fisheye.undistortPoints with the export is off by up to %s deg (the "
                        "fit reports %.3g deg) and fails on %d pixels",
                        name,
                        check["max_error_deg"],
                        reported,
                        check["failed_pixels"],
                    )
        elif acc.kind == "pinhole":
            K = params["K"]  # normalised units of the network input
            fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
            entry["opencv_pinhole"] = {
                "K": normalised_to_pixel_K(fx, fy, cx, cy, *lens_px).tolist(),
                "D": [0.0, 0.0, 0.0, 0.0, 0.0],
            }
        elif acc.kind in PARAM_NAMES:
            # UCM / EUCM / double sphere: the intrinsics in normalised units and in pixels (the
            # projection parameters alpha, beta, xi are unit-free).
            values = dict(zip(PARAM_NAMES[acc.kind], params["params"].tolist()))
            K = normalised_to_pixel_K(values["fx"], values["fy"], values["cx"], values["cy"], *lens_px)
            pixels = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
            pixels.update({k: v for k, v in values.items() if k not in pixels})
            entry[acc.kind] = {"normalised": values, "pixels": {k: float(v) for k, v in pixels.items()}}
        report["lenses"][name] = entry
    if kalibr and acc.kind == "axisymmetric":
        report["kalibr"] = kalibr_camchains(report, lens_px, names, T_lenses)
    return report


def kalibr_camchains(
    report: dict[str, Any],
    lens_px: tuple[int, int],
    names: tuple[str, ...],
    T_lenses: list[torch.Tensor] | None,
) -> dict[str, dict[str, Any]]:
    """Kalibr camchains (``cam0`` = front, ``cam1`` = back) of a report's axisymmetric lenses, one per
    model Kalibr and basalt read; the parametric fits go into the report's lens entries."""
    chains: dict[str, dict[str, Any]] = {m: {} for m in KALIBR_MODELS}
    for index, name in enumerate(names):
        entry = report["lenses"][name]
        p = entry["axisymmetric"]
        cam = AxisymmetricCamera(*(torch.tensor([p[k]], dtype=torch.float64) for k in "bhro"), validate=False)
        fits = {m: fit_parametric(cam, m) for m in ("ds", "eucm", "ucm")}
        entry["parametric_fits"] = {m: f.to_dict() for m, f in fits.items()}
        topic = f"/depth360/{name}/image_raw"
        sources = {"ds": fits["ds"], "eucm": fits["eucm"], "omni": fits["ucm"]}
        for model in KALIBR_MODELS:
            if model == "equidistant":
                if not entry.get("opencv_fisheye"):
                    continue
                cam_entry = kalibr_camera(to_opencv_fisheye(cam, lens_px)[0], lens_px, model, topic)
            else:
                cam_entry = kalibr_camera(sources[model], lens_px, model, topic)
            if index > 0 and T_lenses is not None:
                T = (
                    T_lenses[index].to(torch.float64)
                    @ invert_transform(T_lenses[index - 1].to(torch.float64)[None])[0]
                )
                cam_entry = {"T_cn_cnm1": T.tolist(), **cam_entry}
            chains[model][f"cam{index}"] = cam_entry
    return {m: c for m, c in chains.items() if c}


def write_camera_files(out: Path, report: dict[str, Any]) -> list[Path]:
    """``camera.json`` (everything) and ``camera_opencv.yaml`` (``cv2.FileStorage``: K, D per lens)."""
    paths = [out / "camera.json"]
    paths[0].write_text(json.dumps(report, indent=2))
    entries = {n: e.get("opencv_fisheye") or e.get("opencv_pinhole") for n, e in report["lenses"].items()}
    if any(entries.values()):
        path = out / "camera_opencv.yaml"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        model = "opencv_fisheye" if report["camera_model"] == "axisymmetric" else "pinhole"
        fs.write("model", model)
        fs.write("image_width", int(report["image_width"]))
        fs.write("image_height", int(report["image_height"]))
        fs.write("lenses", ",".join(n for n, e in entries.items() if e))
        for name, e in entries.items():
            if not e:
                continue
            fs.write(f"{name}_K", np.asarray(e["K"], np.float64))
            fs.write(f"{name}_D", np.asarray(e["D"], np.float64).reshape(-1, 1))
            if "max_error_deg" in e:
                fs.write(f"{name}_max_error_deg", float(e["max_error_deg"]))
                fs.write(f"{name}_max_theta_deg", float(e["max_theta_deg"]))
        fs.release()
        paths.append(path)
    for model, chain in report.get("kalibr", {}).items():
        path = out / f"camchain_{model}.yaml"
        header = (
            f"# Kalibr camchain ({model}) of the learned lenses, fitted by depth360.predict; each camera's\n"
            "# max_ray_angle_error_deg is the fitted model's error against the learned lens surface.\n"
        )
        path.write_text(header + yaml.safe_dump(chain, sort_keys=False, default_flow_style=None))
        paths.append(path)
    return paths


# ---------------------------------------------------------------------------------------- the tool
class Predictor:
    """Batched inference of a module on spherical frames, writing every output of one frame.

    The network runs at its lens size; every output is at the input's lens size (:func:`depth_at_size`).
    Frames of one call share one input size.
    """

    def __init__(
        self,
        model: Depth360Module,
        cfg: DictConfig,
        out: Path,
        mask: np.ndarray | None,
        fps: float | None = None,
    ) -> None:
        self.model, self.cfg, self.out = model, cfg, out
        self.device = next(model.parameters()).device
        self.channels_last = bool(cfg.get("channels_last", False))
        if self.channels_last:  # oneDNN's NHWC convolutions: several times faster on CPUs here
            model.to(memory_format=torch.channels_last)
        n = model.n_lenses
        self.mask = mask  # (H, W) bool of the spherical image, or None
        self._lens_masks: dict[tuple[int, int], torch.Tensor] = {}
        self.T_r = [model.T_rf, model.T_rb][:n]
        self.cameras = CameraAccumulator(n)
        self.names = LENS_NAMES[:n] if n == 2 else ("front",)
        self.written: list[str] = []
        self.percentiles = tuple(float(v) for v in cfg.get("colour_percentiles", (2.0, 98.0)))
        write = cfg.write
        self.subdirs = {
            "depth": bool(write.npy or write.png),
            "mask": bool(write.get("mask", True)),
            "vis": bool(write.png),
            "points": bool(write.ply),
        }
        for sub, on in self.subdirs.items():
            if on:
                (out / sub).mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.video: cv2.VideoWriter | None = None
        self.video_path: Path | None = out / "depth.mp4" if fps and write.get("video", True) else None
        self.rerun = RerunLog(out / "recording.rrd", model, self.names) if write.get("rerun", False) else None

    def lens_mask(self, size: tuple[int, int]) -> torch.Tensor | None:
        """The mask M at one lens size ``(H, W)``: ``(L, 1, H, W)`` bool (conservative resampling)."""
        if self.mask is None:
            return None
        if size not in self._lens_masks:
            self._lens_masks[size] = mask_to_lenses(self.mask, self.model.n_lenses, size)
        return self._lens_masks[size]

    def __call__(self, names: list[str], stacks: list[torch.Tensor], full: list[torch.Tensor]) -> None:
        """Predict frames: ``stacks`` at the model's lens size, ``full`` the same frames ``(L, 3, H, W)`` at
        the input's lens size (one size for the call)."""
        model = self.model
        images = torch.stack(stacks).to(self.device)  # (B, L, 3, h, w)
        size = (int(full[0].shape[-2]), int(full[0].shape[-1]))
        with torch.inference_mode():
            net_images = images
            if self.channels_last:
                b, n = images.shape[:2]
                flat = images.flatten(0, 1).contiguous(memory_format=torch.channels_last)
                net_images = flat.unflatten(0, (b, n))
            depth, cameras = model.predict_eval(net_images)
            in_view = torch.stack([c.in_view(*depth.shape[-2:]) for c in cameras], 1)
            valid = in_view & torch.isfinite(depth) & (depth > 0)
            depth, valid = depth_at_size(depth, valid, cameras, size)
            points, _ = robot_frame_points(depth, cameras, self.T_r)
            per_z = torch.stack([c.rays(*size)[0].norm(dim=1, keepdim=True) for c in cameras], 1)
            poses = self.rerun.poses(images) if self.rerun is not None else None
        self.cameras.update(cameras)
        mask = self.lens_mask(size)
        if mask is not None:
            valid = valid & mask.to(valid.device).unsqueeze(0)
        if self.cfg.get("max_depth"):
            valid = valid & (depth <= float(self.cfg.max_depth))
        stride = max(1, int(self.cfg.ply_stride))
        for i, name in enumerate(names):
            rng = (depth[i] * per_z[i]).cpu()
            self._write(name, depth[i].cpu(), rng, points[i].cpu(), valid[i].cpu(), full[i], stride)
            if self.rerun is not None:
                self.rerun.log_frame(
                    len(self.written) - 1, full[i], depth[i].cpu(), points[i].cpu(), valid[i].cpu(), poses[i]
                )

    def _write(
        self,
        name: str,
        depth: torch.Tensor,
        rng: torch.Tensor,
        points: torch.Tensor,
        valid: torch.Tensor,
        stack: torch.Tensor,
        stride: int,
    ) -> None:
        cfg = self.cfg
        valid_sph = lenses_to_spherical(valid)[0].numpy()
        spherical = lenses_to_spherical(depth)[0].numpy().astype(np.float32)  # (H, L W)
        if cfg.nan_invalid:
            spherical = np.where(valid_sph, spherical, np.nan).astype(np.float32)
        if cfg.write.npy:
            np.save(self.out / "depth" / f"{name}.npy", spherical)
        if self.subdirs["mask"]:
            cv2.imwrite(str(self.out / "mask" / f"{name}.png"), valid_sph.astype(np.uint8) * 255)
        if cfg.write.png or self.video_path is not None:
            colour = colorize_range(lenses_to_spherical(rng)[0].numpy(), valid_sph, self.percentiles)
            side = np.concatenate([np.concatenate(list(rgb_stack_to_uint8(stack)), axis=1), colour], axis=1)
            if cfg.write.png:
                cv2.imwrite(str(self.out / "depth" / f"{name}.png"), colour[..., ::-1])
                cv2.imwrite(str(self.out / "vis" / f"{name}.png"), side[..., ::-1])
            if self.video_path is not None:
                self._video_frame(side)
        if cfg.write.ply:
            keep = valid[:, 0, ::stride, ::stride]  # (L, h', w')
            pts = points[:, :, ::stride, ::stride].permute(0, 2, 3, 1)[keep].numpy()
            cols = rgb_stack_to_uint8(stack)[:, ::stride, ::stride][keep.numpy()]
            write_ply(
                self.out / "points" / f"{name}.ply",
                pts,
                cols,
                binary=cfg.ply_format == "binary",
                comments=("depth360 robot frame (x forward, y left, z up; metres)", f"frame {name}"),
            )
        self.written.append(name)

    def _video_frame(self, rgb: np.ndarray) -> None:
        h, w = rgb.shape[:2]
        if self.video is None:
            self.video = cv2.VideoWriter(
                str(self.video_path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h)
            )
            if not self.video.isOpened():
                raise RuntimeError(f"write.video: OpenCV cannot write {self.video_path} (codec mp4v)")
            self._video_size = (h, w)
        if (h, w) != self._video_size:  # a frame of another size: the video keeps its first size
            rgb = cv2.resize(rgb, self._video_size[::-1], interpolation=cv2.INTER_AREA)
        self.video.write(np.ascontiguousarray(rgb[..., ::-1]))

    def close(self) -> list[Path]:
        """Finish the video and the recording; the files written."""
        files = []
        if self.video is not None:
            self.video.release()
            files.append(self.video_path)
        if self.rerun is not None:
            files.append(self.rerun.close())
        return files


class RerunLog:
    """A Rerun recording of a prediction run (``write.rerun=true``; needs ``rerun-sdk``, the ``viz``
    extra): per frame, on the ``frame`` timeline, each lens's input image (``images/<lens>``), its depth
    (``images/<lens>/depth``, Z in metres), the fused 360-degree point cloud in the robot frame
    (``world/robot/points``, coloured) under the robot's pose (``world/robot``), and the trajectory so far
    (``world/trajectory``). The poses chain the pose network's motion between consecutive frames (metric
    where the run trained with J_pose); a model without a pose network stays at the origin."""

    def __init__(self, path: Path, model: Depth360Module, names: tuple[str, ...]) -> None:
        try:
            import rerun as rr
        except ImportError as exc:
            raise ImportError(
                "write.rerun: the Rerun SDK is not installed; pip install 'depth360[viz]' (rerun-sdk)"
            ) from exc
        self.rr, self.path, self.model, self.names = rr, path, model, names
        self.rec = rr.RecordingStream("depth360_predict")
        self.rec.save(str(path))
        # REP-103 robot frame: z up, right-handed.
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.previous: torch.Tensor | None = None
        self.pose = torch.eye(4, dtype=torch.float64)
        self.track: list[list[float]] = []

    def poses(self, images: torch.Tensor) -> list[torch.Tensor]:
        """The robot's pose (robot frame of the first frame, ``(4, 4)``) at each of ``(B, L, 3, h, w)``
        consecutive frames."""
        model, out = self.model, []
        T_rf = model.T_rf.to(torch.float64).cpu()
        for image in images:
            if self.previous is not None and model.pose_net is not None:
                offset = torch.full((1,), -1.0, dtype=image.dtype, device=image.device)
                # T (this frame's front-lens points -> the previous frame's): the previous frame sees
                # this one's robot at inv(T_rf) T T_rf.
                T = model.predict_pose(image.unsqueeze(0), self.previous.unsqueeze(0), offset)[0]
                motion = invert_transform(T_rf.unsqueeze(0))[0] @ T.to(torch.float64).cpu() @ T_rf
                self.pose = self.pose @ motion
            self.previous = image
            out.append(self.pose.clone())
        return out

    def log_frame(
        self,
        index: int,
        stack: torch.Tensor,
        depth: torch.Tensor,
        points: torch.Tensor,
        valid: torch.Tensor,
        pose: torch.Tensor,
    ) -> None:
        rr, rec = self.rr, self.rec
        rec.set_time("frame", sequence=index)
        images = rgb_stack_to_uint8(stack)
        for lens, name in enumerate(self.names):
            rec.log(f"images/{name}", rr.Image(images[lens]))
            z = np.where(valid[lens, 0].numpy(), depth[lens, 0].numpy(), 0.0).astype(np.float32)
            rec.log(f"images/{name}/depth", rr.DepthImage(z, meter=1.0))
        keep = valid[:, 0]
        pts = points.permute(0, 2, 3, 1)[keep].numpy()
        rec.log(
            "world/robot",
            rr.Transform3D(translation=pose[:3, 3].numpy(), mat3x3=pose[:3, :3].numpy()),
        )
        rec.log("world/robot/points", rr.Points3D(pts, colors=images[keep.numpy()]))
        self.track.append(pose[:3, 3].tolist())
        rec.log("world/trajectory", rr.LineStrips3D([self.track]))

    def close(self) -> Path:
        self.rec.flush()
        self.rec.disconnect()
        return self.path


def run(cfg: DictConfig) -> dict[str, Any]:
    """Predict as configured; returns the summary (also written to ``<out>/summary.json``)."""
    if cfg.ply_format not in ("binary", "ascii"):
        raise ValueError(f"ply_format: expected 'binary' or 'ascii', got {cfg.ply_format!r}")
    if int(cfg.batch_size) < 1:
        raise ValueError(f"batch_size: expected >= 1, got {cfg.batch_size}")
    if cfg.on_error not in ("skip", "raise"):
        raise ValueError(f"on_error: expected 'skip' or 'raise', got {cfg.on_error!r}")
    ckpt = checkpoint_path(cfg.ckpt)
    if cfg.get("input") in (None, "", "???"):
        raise ValueError("input: expected an image, a folder of images or a video")
    src = Path(str(cfg.input)).expanduser()
    kind = input_kind(src)
    if cfg.get("out") in (None, "", "???"):
        raise ValueError("out: expected an output folder")
    out = Path(str(cfg.out)).expanduser()
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    camera = OmegaConf.to_container(cfg.camera, resolve=True) if cfg.get("camera") else None
    model = load_model(ckpt, camera=camera, map_location=str(cfg.device))
    if cfg.get("mask"):
        mask_path: Path | None = Path(str(cfg.mask)).expanduser()
        mask = load_mask(mask_path, model)
    else:
        mask_path = dataset_mask_path(checkpoint_run_config(ckpt))
        mask = load_mask(mask_path, model, "mask (from the checkpoint's dataset)") if mask_path else None
        if mask is None:
            log.warning("no mask: set mask=<file>; only out-of-view pixels are dropped")
    out.mkdir(parents=True, exist_ok=True)
    fps = video_fps(src, int(cfg.frame_step)) if kind == "video" else None
    predictor = Predictor(model, cfg, out, mask, fps=fps)
    total, frames = iter_frames(src, kind, frame_step=int(cfg.frame_step), max_frames=cfg.get("max_frames"))
    skipped: list[dict[str, str]] = []
    lens_px: tuple[int, int] | None = None
    names: list[str] = []
    stacks: list[torch.Tensor] = []
    fulls: list[torch.Tensor] = []
    show = bool(cfg.progress) and kind != "image"
    with tqdm(total=total, desc=f"depth360.predict {src.name}", unit="frame", disable=not show) as bar:
        for frame in frames:
            try:
                if frame.image is None:
                    raise DataError(frame.error or f"{frame.name}: unreadable frame")
                check_aspect(frame.image.shape, model, f"input: {src if kind == 'image' else frame.name}")
                stack = spherical_to_lenses(frame.image, model)
            except DataError as exc:
                if kind == "image" or cfg.on_error == "raise":
                    raise
                skipped.append({"frame": frame.name, "reason": str(exc)})
                tqdm.write(f"depth360.predict: skipped {frame.name}: {exc}")
                log.warning("skipped %s: %s", frame.name, exc)
                bar.update(1)
                continue
            image_full = spherical_to_lens_images(frame.image, model.n_lenses)
            if stacks and image_full.shape != fulls[0].shape:  # one input size per batch
                predictor(names, stacks, fulls)
                bar.update(len(names))
                names, stacks, fulls = [], [], []
            if lens_px is None:
                lens_px = (int(image_full.shape[-2]), int(image_full.shape[-1]))
            names.append(frame.name)
            stacks.append(stack)
            fulls.append(image_full)
            if len(stacks) == int(cfg.batch_size):
                predictor(names, stacks, fulls)
                bar.update(len(names))
                names, stacks, fulls = [], [], []
        if stacks:
            predictor(names, stacks, fulls)
            bar.update(len(names))
    extra_files = predictor.close()
    summary: dict[str, Any] = {
        "checkpoint": str(ckpt),
        "input": str(src),
        "kind": kind,
        "frames": len(predictor.written),
        "skipped": skipped,
        "mask": str(mask_path) if mask is not None else None,
        "outputs": str(out),
        "files": [str(p) for p in extra_files],
    }
    if not predictor.written:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        raise DataError(
            f"input: no frame of {src} could be used ({len(skipped)} skipped; see {out / 'summary.json'})"
        )
    if cfg.write.camera and lens_px is not None:
        size = tuple(cfg.camera_image_size) if cfg.get("camera_image_size") else lens_px
        report = camera_report(
            predictor.cameras,
            (int(size[0]), int(size[1])),
            predictor.names,
            kalibr=bool(cfg.write.get("kalibr", True)),
            T_lenses=[t.detach().cpu() for t in predictor.T_r],
        )
        summary["camera_files"] = [str(p) for p in write_camera_files(out, report)]
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"depth360.predict: {len(predictor.written)} frame(s) -> {out}"
        + (
            f" ({len(skipped)} skipped: {', '.join(s['frame'] for s in skipped)})"
            if skipped
            else " (0 skipped)"
        )
    )
    return summary


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="predict")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
