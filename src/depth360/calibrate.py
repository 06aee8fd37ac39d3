"""``depth360-calibrate input=<video | folder> velocities=<csv> out=<folder>``: calibrate a dual-fisheye
360-degree camera from a video nobody calibrated.

What it does, in order (each step resumable; ``resume=true`` continues an interrupted run):

1. **Import** each input (a video or an image folder of side-by-side front | back fisheye frames, or a
   RICOH THETA S live stream with ``frame_layout=theta_s``) with its velocity log (``time, v, omega``)
   into a GS-style dataset under ``<out>/data`` (:mod:`depth360.data.import_theta`: frames inside the
   log's time range, velocities interpolated at the frame times, the image-circle mask ANDed with
   ``mask``). The velocities make the result metric (J_pose); the lens itself needs no scale.
2. **Train** ``+experiment=calibrate``: rung d of the self-supervision ladder (docs/lens.md), depth,
   pose and a global axisymmetric lens per side from J_bimg + J_sm + J_pose, the configuration the lens
   study found reliable, with the schedule sized from the number of frames: ``epochs`` passes over the
   frames (``min_steps`` .. ``max_steps``; the default gives rung d's 2500 steps for its 1500 frames),
   60 % of them the pose warm-up and the lens held until 72 % (rung d's 1500 / 1800 of 2500).
   Lightning's progress bar shows the ETA; ``last.ckpt`` is written every ``checkpoint_every`` steps
   and on SIGTERM.
3. **Export** the learned lens (``depth360.predict`` on ``report_frames`` frames of the video):
   ``camera.json`` (the axisymmetric lens, OpenCV fisheye ``K``, ``D``, the parametric fits),
   ``camera_opencv.yaml`` (``cv2.FileStorage``) and ``camchain_<model>.yaml`` (Kalibr: double sphere,
   EUCM, Mei / omni, equidistant), each with its ray-angle error against the learned lens; and a
   one-page report (``report.png``, ``report.html``): ray angle against image radius per lens, the
   principal point, an undistorted frame, the training curves. With ``true_camera`` (a ``camera.json``
   holding the true lenses, e.g. the simulator's) the learned lens is scored against it
   (``calibration.json``: median / max ray-angle error, principal-point error as a fraction of the
   image size).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import cv2
import hydra
import numpy as np
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from depth360 import CONF_DIR
from depth360.config_checks import ConfigError
from depth360.data.import_theta import frame_files
from depth360.data.io import FRAME_SUFFIXES, VIDEO_SUFFIXES, DataError, natural_key

log = logging.getLogger(__name__)

LAYOUTS = ("side_by_side", "theta_s")


# ---------------------------------------------------------------------------------------- inputs
def _as_list(value: Any) -> list[str]:
    if value in (None, "", "???"):
        return []
    if isinstance(value, (list, tuple, ListConfig)):
        return [str(v) for v in value]
    return [str(value)]


def first_frame(path: Path) -> np.ndarray:
    """The first frame (BGR) of a video or an image folder; errors name the input."""
    if path.is_dir():
        files = frame_files(path)
        if not files:
            raise DataError(f"input: {path} holds no frames ({', '.join(FRAME_SUFFIXES)})")
        frame = cv2.imread(str(files[0]), cv2.IMREAD_COLOR)
        if frame is None:
            raise DataError(f"input: {files[0]}: unreadable or corrupt image")
        return frame
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise DataError(
            f"input: {path} is neither a video ({', '.join(VIDEO_SUFFIXES)}) nor a folder of frames"
        )
    cap = cv2.VideoCapture(str(path))
    ok, frame = cap.read() if cap.isOpened() else (False, None)
    cap.release()
    if not ok or frame is None:
        raise DataError(f"input: {path}: OpenCV cannot read a frame of this video")
    return frame


def import_config(cfg: DictConfig, source: Path, velocities: Path, data_root: Path):
    """The :class:`~depth360.data.import_theta.ThetaImportConfig` of one input."""
    from depth360.data.import_theta import LensCrop, ThetaImportConfig

    common = {
        "input": str(source),
        "velocities": str(velocities),
        "out": str(data_root),
        "name": source.stem,
        "split": "train",
        "fps": cfg.get("fps"),
        "times": cfg.get("times"),
        "time_offset": float(cfg.get("time_offset", 0.0)),
        "lens_size": int(cfg.lens_size),
        "robot_mask": str(cfg.mask) if cfg.get("mask") else None,
        "image_ext": ".png",
        "progress": bool(cfg.progress),
        "rig": OmegaConf.to_container(cfg.rig, resolve=True),
    }
    if cfg.frame_layout == "theta_s":
        return ThetaImportConfig(**common)
    frame = first_frame(source)
    h, w = frame.shape[:2]
    if w != 2 * h:
        raise DataError(
            f"input: {source}: frames are {w}x{h}; frame_layout=side_by_side expects front | back fisheye "
            f"squares side by side (width = 2 x height)"
        )
    r = h // 2
    return ThetaImportConfig(
        **common,
        frame_size=[w, h],
        radius=r,
        front=LensCrop([r, r], False, None),
        back=LensCrop([w - r, r], False, None),
    )


def import_inputs(cfg: DictConfig, data_root: Path) -> dict[str, int]:
    """Import every input into ``data_root`` (skipped where a sequence of that name exists)."""
    from depth360.data.import_theta import import_theta

    inputs, logs = _as_list(cfg.input), _as_list(cfg.velocities)
    if not inputs:
        raise ConfigError(
            "input: expected a video or an image folder (or a list of them), or dataset=<GS root>"
        )
    if len(logs) != len(inputs):
        raise ConfigError(
            f"velocities: expected one velocity log (CSV: time, v, omega) per input, got {len(logs)} for "
            f"{len(inputs)} input(s)"
        )
    if cfg.frame_layout not in LAYOUTS:
        raise ConfigError(f"frame_layout: expected one of {list(LAYOUTS)}, got {cfg.frame_layout!r}")
    stems = [Path(p).stem for p in inputs]
    if len(set(stems)) != len(stems):
        raise ConfigError(f"input: two inputs share a name ({stems}); each becomes a sequence of that name")
    written: dict[str, int] = {}
    for source, velocities in zip(inputs, logs):
        source, velocities = Path(source).expanduser(), Path(velocities).expanduser()
        if not source.exists():
            raise DataError(f"input: no such video or folder: {source}")
        if data_root.is_dir() and any(data_root.glob(f"{source.stem}*/images")):
            log.info("calibrate: %s already imported (resume)", source)
            continue
        report = import_theta(import_config(cfg, source, velocities, data_root))
        print(f"depth360.calibrate: imported {source}: {report.summary()}")
        written.update(report.sequences)
    return written


def train_frames(data_root: Path) -> int:
    """Frames of the train split of a GS-style dataset."""
    from depth360.data.io import read_split

    return sum(len(frame_files(data_root / name / "images")) for name in read_split(data_root, "train"))


# ---------------------------------------------------------------------------------------- schedule
def schedule(frames: int, cfg: DictConfig) -> dict[str, int]:
    """Steps and warm-ups for a video of ``frames`` frames (``steps`` overrides the total)."""
    batch = int(cfg.batch_size)
    if cfg.get("steps"):
        total = int(cfg.steps)
    else:
        total = round(float(cfg.epochs) * frames / batch)
        total = max(int(cfg.min_steps), min(int(cfg.max_steps), total))
    if total < 2:
        raise ConfigError(f"steps: expected at least 2 training steps, got {total}")
    return {
        "max_steps": total,
        "pose_warmup_steps": int(round(float(cfg.pose_warmup_fraction) * total)),
        "camera_warmup_steps": int(round(float(cfg.camera_warmup_fraction) * total)),
        "batch_size": batch,
    }


def train_overrides(cfg: DictConfig, data_root: Path, train_dir: Path, plan: dict[str, int]) -> list[str]:
    """The ``train.py`` overrides of the calibration run (plus the user's ``train_overrides``)."""
    size = int(cfg.lens_size)
    overrides = [
        "+experiment=calibrate",
        f"data.real_root={data_root}",
        f"data.lens_size=[{size},{size}]",
        f"data.batch_size_real={plan['batch_size']}",
        f"data.num_workers={int(cfg.num_workers)}",
        f"paths.output_dir={train_dir}",
        f"paths.cache_dir={train_dir / 'cache'}",
        f"seed={int(cfg.seed)}",
        f"trainer.max_steps={plan['max_steps']}",
        f"model.optim.pose_warmup_steps={plan['pose_warmup_steps']}",
        f"model.optim.camera_warmup_steps={plan['camera_warmup_steps']}",
        f"callbacks.last_checkpoint.every_n_train_steps={int(cfg.checkpoint_every)}",
        "logger=csv",
    ]
    return overrides + _as_list(cfg.get("train_overrides"))


def train(cfg: DictConfig, data_root: Path, train_dir: Path, plan: dict[str, int]) -> Path:
    """Run (or resume) the calibration training; returns ``last.ckpt``."""
    from hydra import compose

    from depth360.train import run_and_collect

    last = train_dir / "checkpoints" / "last.ckpt"
    overrides = train_overrides(cfg, data_root, train_dir, plan)
    done = train_dir / "trained.json"
    if done.is_file() and last.is_file():
        if json.loads(done.read_text()).get("max_steps") == plan["max_steps"]:
            log.info("calibrate: training finished already (%s)", done)
            return last
    if last.is_file():
        if not cfg.resume:
            raise ConfigError(
                f"out: {train_dir} holds a calibration run already; resume=true continues it, or choose "
                "another out"
            )
        overrides.append(f"ckpt_path={last}")
        print(f"depth360.calibrate: resuming from {last}")
    train_cfg = compose(config_name="train", overrides=overrides)
    run_and_collect(train_cfg)
    if not last.is_file():
        raise RuntimeError(f"calibrate: the training wrote no {last}")
    done.write_text(json.dumps({**plan, "overrides": overrides}, indent=1))
    return last


# ---------------------------------------------------------------------------------------- export
def sample_frames(data_root: Path, count: int, folder: Path) -> Path:
    """``count`` frames spread over the train sequences, copied into ``folder``."""
    from depth360.data.io import read_split

    files = [p for name in read_split(data_root, "train") for p in frame_files(data_root / name / "images")]
    if not files:
        raise DataError(f"{data_root}: no train frames")
    picks = sorted({int(i) for i in np.linspace(0, len(files) - 1, max(1, count))})
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    for k, i in enumerate(picks):
        shutil.copyfile(files[i], folder / f"{k:03d}_{files[i].parent.parent.name}_{files[i].name}")
    return folder


def export(cfg: DictConfig, ckpt: Path, data_root: Path, out: Path) -> dict[str, Any]:
    """Camera files and predictions of ``report_frames`` frames (``depth360.predict``)."""
    from hydra import compose

    from depth360.predict import run as predict

    frames = sample_frames(data_root, int(cfg.report_frames), out / "report" / "frames")
    pred_dir = out / "report" / "predictions"
    overrides = [
        f"ckpt={ckpt}",
        f"input={frames}",
        f"out={pred_dir}",
        f"mask={data_root / 'mask.png'}",
        "write.ply=false",
        f"progress={str(bool(cfg.progress)).lower()}",
    ]
    summary = predict(compose(config_name="predict", overrides=overrides))
    for name in summary.get("camera_files", []):
        shutil.copyfile(name, out / Path(name).name)
    return json.loads((out / "camera.json").read_text())


def learned_cameras(camera: dict[str, Any]):
    """The axisymmetric cameras of a ``camera.json`` written by predict, per lens name."""
    from depth360.cameras import AxisymmetricCamera

    if camera.get("camera_model") != "axisymmetric":
        raise ValueError(f"camera.json: expected an axisymmetric camera, got {camera.get('camera_model')!r}")
    return {
        name: AxisymmetricCamera(*(torch.tensor([e["axisymmetric"][k]], dtype=torch.float64) for k in "bhro"))
        for name, e in camera["lenses"].items()
    }


def score(cameras: dict[str, Any], true_camera: Path) -> dict[str, dict[str, float]]:
    """Each learned lens against the true one of a ``camera.json`` (``{"lenses": {name: {"lens"}}}``)."""
    from depth360.cameras import Lens
    from depth360.metrics import camera_errors

    data = json.loads(Path(true_camera).read_text())
    out = {}
    for name, cam in cameras.items():
        if name not in data.get("lenses", {}):
            raise DataError(f"true_camera: {true_camera} has no lens {name!r} (field lenses.{name}.lens)")
        out[name] = camera_errors(cam, Lens.from_dict(data["lenses"][name]["lens"]))
    return out


# ---------------------------------------------------------------------------------------- report
def ray_angle_curve(unproject, pp: tuple[float, float], n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Ray angle (degrees) against the distance from the principal point ``pp`` (fraction of the
    image's half-width) along the image's horizontal line through it; ``unproject(uv (N, 2)) -> (rays
    (N, 3), valid (N,))``. NaN where the model sees no ray."""
    du = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
    uv = torch.stack([pp[0] + du, torch.full_like(du, pp[1])], dim=-1)
    rays, valid = unproject(uv)
    rays = rays / rays.norm(dim=-1, keepdim=True)
    theta = torch.rad2deg(torch.acos(rays[:, 2].clamp(-1.0, 1.0)))
    theta[~valid] = float("nan")
    return du.numpy(), theta.numpy()


def principal_point(camera) -> tuple[float, float]:
    """Image point (normalised units) of the optical axis of a one-camera batch."""
    axis = torch.tensor([[[0.0, 0.0, 1.0]]], dtype=torch.float64)
    uv, _ = camera.project_points(axis)
    return float(uv[0, 0, 0]), float(uv[0, 0, 1])


def undistorted(image: np.ndarray, opencv: dict[str, Any], fov_deg: float = 120.0) -> np.ndarray:
    """A perspective view (``fov_deg`` wide) of one lens image through its OpenCV fisheye export."""
    h, w = image.shape[:2]
    K, D = np.asarray(opencv["K"], np.float64), np.asarray(opencv["D"], np.float64)
    scale = opencv["image_width"] / w
    K = K.copy()
    K[:2] /= scale
    f = (w / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    P = np.array([[f, 0, w / 2.0 - 0.5], [0, f, h / 2.0 - 0.5], [0, 0, 1]], np.float64)
    maps = cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), P, (w, h), cv2.CV_32FC1)
    return cv2.remap(image, *maps, interpolation=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)


def training_curves(train_dir: Path) -> dict[str, tuple[list[int], list[float]]]:
    """``{term: (steps, values)}`` of the CSV logger's training losses (every resumed version)."""
    curves: dict[str, tuple[list[int], list[float]]] = {}
    for path in sorted(
        (train_dir / "csv").glob("version_*/metrics.csv"), key=lambda p: natural_key(p.parent.name)
    ):
        with path.open(newline="") as fh:
            for row in csv.DictReader(fh):
                for key in ("train/J_bimg", "train/J_pose", "train/J"):
                    if row.get(key) not in (None, "") and row.get("step") not in (None, ""):
                        steps, values = curves.setdefault(key, ([], []))
                        steps.append(int(float(row["step"])))
                        values.append(float(row[key]))
    return curves


def write_report(
    out: Path,
    camera: dict[str, Any],
    cameras: dict[str, Any],
    scores: dict[str, dict[str, float]] | None,
    true_camera: Path | None,
    train_dir: Path,
    summary: dict[str, Any],
) -> list[Path]:
    """``report.png`` and ``report.html``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from depth360.cameras import Lens

    true = json.loads(Path(true_camera).read_text()) if true_camera else None
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    ax = axes[0, 0]
    for name, cam in cameras.items():
        learned = lambda uv, cam=cam: tuple(x[0] for x in cam.unproject_uv(uv.unsqueeze(0)))  # noqa: E731
        du, theta = ray_angle_curve(learned, principal_point(cam))
        (line,) = ax.plot(du, theta, label=f"{name}, learned")
        if true and name in true.get("lenses", {}):
            lens = Lens.from_dict(true["lenses"][name]["lens"])
            du, theta = ray_angle_curve(lens.unproject, (lens.cx, lens.cy))
            ax.plot(du, theta, "--", color=line.get_color(), label=f"{name}, true")
    ax.set_xlabel("distance from the principal point (image half-widths)")
    ax.set_ylabel("ray angle from the optical axis (deg)")
    ax.set_title("ray angle against image radius")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)

    ax = axes[0, 1]
    ax.axis("off")
    lines = [f"frames: {summary['frames']}, steps: {summary['plan']['max_steps']}", ""]
    for name, entry in camera["lenses"].items():
        ocv = entry.get("opencv_fisheye") or {}
        K = np.asarray(ocv.get("K", np.eye(3)))
        lines.append(f"{name}: principal point ({K[0, 2]:.2f}, {K[1, 2]:.2f}) px of {camera['image_width']}")
        lines.append(f"  OpenCV fisheye fit: max {ocv.get('max_error_deg', float('nan')):.3f} deg")
        for model, fit in entry.get("parametric_fits", {}).items():
            lines.append(
                f"  {model} fit: median {fit['median_error_deg']:.3f}, max {fit['max_error_deg']:.3f} deg"
            )
        if scores and name in scores:
            s = scores[name]
            lines.append(
                f"  vs the true lens: median {s['ray_err_median_deg']:.3f}, "
                f"max {s['ray_err_max_deg']:.3f} deg, "
                f"principal point {100 * s['principal_point_err']:.2f} % of the image"
            )
        lines.append("")
    ax.text(0, 1, "\n".join(lines), va="top", family="monospace", fontsize=8)

    ax = axes[1, 0]
    frames = sorted((out / "report" / "frames").iterdir())
    if frames:
        image = cv2.imread(str(frames[len(frames) // 2]))
        half = image.shape[1] // 2
        front = camera["lenses"].get("front", {}).get("opencv_fisheye")
        views = [image[:, :half]]
        if front:
            views.append(undistorted(image[:, :half], front))
        ax.imshow(np.concatenate(views, axis=1)[..., ::-1])
        ax.set_title("front lens | undistorted (learned lens, 120 deg view)")
    ax.axis("off")

    ax = axes[1, 1]
    curves = {k: v for k, v in training_curves(train_dir).items() if k != "train/J"}
    for key, (steps, values) in curves.items():
        ax.plot(steps, values, label=key, lw=0.8)
    if curves:
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no training losses logged yet", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("step")
    ax.set_title("training losses")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    png = out / "report.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)

    rows = "".join(
        f"<tr><td>{n}</td><td>{s['ray_err_median_deg']:.3f}</td><td>{s['ray_err_max_deg']:.3f}</td>"
        f"<td>{100 * s['principal_point_err']:.2f} %</td></tr>"
        for n, s in (scores or {}).items()
    )
    table = (
        "<table><tr><th>lens</th><th>median ray-angle error (deg)</th><th>max (deg)</th>"
        f"<th>principal point error</th></tr>{rows}</table>"
        if rows
        else "<p>No true lens given (true_camera=): the learned lens is shown, not scored.</p>"
    )
    files = "".join(f'<li><a href="{p.name}">{p.name}</a></li>' for p in sorted(out.glob("camchain_*.yaml")))
    html = out / "report.html"
    html.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><title>depth360 calibration</title></head><body>"
        f"<h1>depth360 calibration</h1><p>{summary['frames']} frames, "
        f"{summary['plan']['max_steps']} steps.</p>"
        f"{table}<img src='report.png' style='max-width:100%'>"
        "<h2>Files</h2><ul><li><a href='camera.json'>camera.json</a></li>"
        f"<li><a href='camera_opencv.yaml'>camera_opencv.yaml</a> (cv2.FileStorage)</li>{files}</ul>"
        "</body></html>"
    )
    return [png, html]


# ---------------------------------------------------------------------------------------- the tool
def run(cfg: DictConfig) -> dict[str, Any]:
    """Import, train, export and report as configured; returns ``calibration.json``'s content."""
    if cfg.get("out") in (None, "", "???"):
        raise ConfigError("out: expected an output folder")
    out = Path(str(cfg.out)).expanduser().resolve()
    out.mkdir(parents=True, exist_ok=True)
    if cfg.get("dataset"):
        data_root = Path(str(cfg.dataset)).expanduser().resolve()
        if not (data_root / "dataset.yaml").is_file():
            raise DataError(f"dataset: {data_root} is not a GS-style dataset (no dataset.yaml)")
        if _as_list(cfg.get("input")):
            raise ConfigError(
                "input, dataset: give one of them (dataset= trains on an existing GS-style dataset)"
            )
    else:
        data_root = out / "data"
        import_inputs(cfg, data_root)
    frames = train_frames(data_root)
    plan = schedule(frames, cfg)
    print(
        f"depth360.calibrate: {frames} frames -> {plan['max_steps']} steps (pose warm-up "
        f"{plan['pose_warmup_steps']}, lens held until {plan['camera_warmup_steps']})"
    )
    train_dir = out / "train"
    ckpt = train(cfg, data_root, train_dir, plan)
    camera = export(cfg, ckpt, data_root, out)
    cameras = learned_cameras(camera)
    true_camera = Path(str(cfg.true_camera)).expanduser() if cfg.get("true_camera") else None
    scores = score(cameras, true_camera) if true_camera else None
    summary: dict[str, Any] = {
        "data": str(data_root),
        "frames": frames,
        "plan": plan,
        "checkpoint": str(ckpt),
        "true_camera": str(true_camera) if true_camera else None,
        "errors": scores,
    }
    summary["report"] = [
        str(p) for p in write_report(out, camera, cameras, scores, true_camera, train_dir, summary)
    ]
    (out / "calibration.json").write_text(json.dumps(summary, indent=2))
    msg = f"depth360.calibrate: the learned lens -> {out / 'camera.json'}, report {out / 'report.html'}"
    if scores:
        msg += "; vs the true lens: " + ", ".join(
            f"{n} {s['ray_err_median_deg']:.2f} deg median, "
            f"principal point {100 * s['principal_point_err']:.2f} %"
            for n, s in scores.items()
        )
    print(msg)
    return summary


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="calibrate")
def _main(cfg: DictConfig) -> None:
    try:
        run(cfg)
    except (ConfigError, DataError) as exc:
        print(f"depth360.calibrate: error: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None


def main() -> None:
    """``depth360-calibrate input=<video | folder> velocities=<csv> out=<folder> [key=value ...]``."""
    _main()


if __name__ == "__main__":
    main()
