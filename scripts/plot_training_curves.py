"""Training curves of runs: each loss term per step (smoothed) and the validation depth metrics.

    python scripts/plot_training_curves.py --out docs/figures/ladder_curves.png \
        --run "a=runs/selfsup_oracle_pose" --run "b=runs/selfsup_learned_pose" \
        [--terms J_bimg J_pose] [--metric val/sim/abs_rel_ms [val/sim/camera/front/ray_err_median_deg]]
        [--smooth 50]

Each ``--run`` is ``label=<run dir>``; every ``metrics.csv`` under it (Lightning's CSV logger; a resumed
run has one per session, read oldest first) is read. One panel per loss term (a running mean over
``--smooth`` steps), one per validation metric at each validation step.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _figures import save


def read_metrics(run: Path) -> list[dict[str, str]]:
    files = sorted(run.rglob("metrics.csv"), key=lambda p: p.stat().st_mtime)
    if not files:
        raise FileNotFoundError(f"{run}: no metrics.csv (train with logger=csv)")
    rows: list[dict[str, str]] = []
    for path in files:
        with open(path, newline="") as f:
            new = list(csv.DictReader(f))
        # A resumed session restarts at its checkpoint's step: its rows replace the earlier ones from there.
        first = min((int(r["step"]) for r in new), default=None)
        rows = [r for r in rows if first is None or int(r["step"]) < first] + new
    return rows


def series(rows: list[dict[str, str]], key: str) -> tuple[np.ndarray, np.ndarray]:
    pts = [(int(r["step"]), float(r[key])) for r in rows if r.get(key)]
    if not pts:
        return np.zeros(0), np.zeros(0)
    steps, values = np.array(pts).T
    return steps, values


def running_mean(x: np.ndarray, n: int) -> np.ndarray:
    if len(x) < n or n <= 1:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    return np.concatenate([c[1:n] / np.arange(1, n), (c[n:] - c[:-n]) / n])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="append", required=True, help="label=<run dir>")
    ap.add_argument("--terms", nargs="+", default=["J_bimg", "J_pose"])
    ap.add_argument("--metric", nargs="+", default=["val/sim/abs_rel_ms"])
    ap.add_argument("--smooth", type=int, default=50)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    runs = [(r.split("=", 1)[0], read_metrics(Path(r.split("=", 1)[1]))) for r in args.run]
    panels = [f"train/{t}" for t in args.terms] + list(args.metric)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.2), squeeze=False)
    for ax, key in zip(axes[0], panels):
        for label, rows in runs:
            steps, values = series(rows, key)
            if not len(steps):
                continue
            if key.startswith("train/"):
                ax.plot(steps, running_mean(values, args.smooth), label=label, lw=1.2)
            else:
                ax.plot(steps, values, "o-", label=label, lw=1.2)
        smoothed = f" (mean over {args.smooth} steps)" if key.startswith("train/") else ""
        ax.set_title(key + smoothed, fontsize=8)
        ax.set_xlabel("step", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    save(fig, args.out)


if __name__ == "__main__":
    main()
