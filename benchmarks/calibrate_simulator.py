"""End-to-end check of ``depth360-calibrate`` on simulator videos of a lens the tool is not told about.

    python benchmarks/calibrate_simulator.py --preset ladder_equisolid --out runs/calib_equisolid \
        [--sequences 30] [--cache-dir data_cache] [--result docs/results/calibrate/ladder_equisolid_s0.json]
        [-- <extra calibrate overrides, e.g. steps=200 seed=1>]

Generates the preset if missing (``depth360.sim``: the ladder's 30 training rooms through, by default,
an off-centre equisolid 200-degree lens), writes each clean training sequence as an MJPEG video (quality
100, the simulator's 5 fps) with its velocity log, and runs the calibration tool on the videos with the
dataset's mask; the tool starts from its mid-range lens and never sees the true one until it is scored
against it (``true_camera``). Prints the learned lens's median / max ray-angle error and principal-point
error per lens and writes them, with the run's wall time, to ``--result``. About an hour per run on
this 2-core machine (2500 steps at 128 px); resumable (run the same command again).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import cv2


def write_videos(gs: Path, folder: Path, count: int) -> tuple[list[Path], list[Path]]:
    """The first ``count`` training sequences of a GS root as MJPEG videos + velocity logs."""
    names = (gs / "splits" / "train.txt").read_text().split()[:count]
    folder.mkdir(parents=True, exist_ok=True)
    videos, logs = [], []
    for name in names:
        video, log = folder / f"{name}.avi", folder / f"{name}.csv"
        if not video.is_file():
            frames = sorted((gs / name / "images").iterdir())
            first = cv2.imread(str(frames[0]))
            tmp = folder / f".{name}.avi"
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, first.shape[1::-1])
            writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
            for f in frames:
                writer.write(cv2.imread(str(f)))
            writer.release()
            tmp.replace(video)
        shutil.copyfile(gs / name / "velocities.csv", log)
        videos.append(video)
        logs.append(log)
    return videos, logs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="ladder_equisolid")
    ap.add_argument("--out", required=True)
    ap.add_argument("--sequences", type=int, default=30)
    ap.add_argument("--cache-dir", default="data_cache")
    ap.add_argument("--result", default=None)
    ap.add_argument("overrides", nargs="*", help="extra depth360.calibrate overrides (after --)")
    args = ap.parse_args()

    from hydra import compose, initialize_config_dir

    from depth360 import CONF_DIR
    from depth360.calibrate import run
    from depth360.sim import ensure_builtin

    start = time.time()
    paths = ensure_builtin(args.preset, cache_dir=args.cache_dir, progress=True)
    gs = paths.gs_sim_root or paths.gs_root  # the clean domain's sequences where the preset has them
    out = Path(args.out).resolve()
    videos, logs = write_videos(gs, out / "videos", args.sequences)
    overrides = [
        f"input=[{','.join(map(str, videos))}]",
        f"velocities=[{','.join(map(str, logs))}]",
        f"out={out / 'calibration'}",
        f"mask={gs / 'mask.png'}",
        f"true_camera={gs / (gs / 'splits' / 'train.txt').read_text().split()[0] / 'camera.json'}",
        f"hydra.run.dir={out / 'hydra'}",
        *args.overrides,
    ]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        summary = run(compose("calibrate", overrides=overrides))
    result = {
        "preset": args.preset,
        "sequences": len(videos),
        "frames": summary["frames"],
        "plan": summary["plan"],
        "errors": summary["errors"],
        "wall_min": (time.time() - start) / 60.0,
        "command": " ".join(["python", "benchmarks/calibrate_simulator.py", *sys.argv[1:]]),
    }
    for lens, err in summary["errors"].items():
        print(
            f"{args.preset} {lens}: median {err['ray_err_median_deg']:.3f} deg, "
            f"max {err['ray_err_max_deg']:.3f} deg, "
            f"principal point {100 * err['principal_point_err']:.2f} % of the image"
        )
    if args.result:
        Path(args.result).parent.mkdir(parents=True, exist_ok=True)
        Path(args.result).write_text(json.dumps(result, indent=2))
        print(f"wrote {args.result}")


if __name__ == "__main__":
    main()
