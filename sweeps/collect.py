"""Collect a sweep's runs into one table: mean ± std over seeds per experiment.

    python sweeps/collect.py <multirun dir> [--out <dir>] [--name table1]

Reads every ``results.json`` under the folder (``depth360.results`` writes one per run, in the run's
output folder) and writes ``<out>/<name>.md`` (markdown), ``<out>/<name>.csv`` (one line per
experiment: mean and std of each metric) and ``<out>/<name>_runs.csv`` (one line per run). Each
experiment's row shows its own evaluation mode (``report.median_scaled``: raw or median-scaled
metrics of ``report.eval_set``), its Table I label, the seeds it ran with and the wall time. Runs of a
Hydra job folder without ``results.json`` (failed or unfinished) are listed as missing.

Only the standard library: it runs anywhere the results files are.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import sys
from collections.abc import Iterable
from pathlib import Path

RESULTS_FILE = "results.json"
#: Reference rows beside every table (``view_metrics`` of the results files).
REFERENCES = {
    "oracle": "oracle (GT through the model's clamps, true lens)",
    "constant": "constant (median GT)",
}
#: Secondary Abs-Rel columns: Z-depth within 80 degrees of the axis, Z over the whole image circle.
SECONDARY = {"z80": "Z Abs-Rel (≤80°)", "z": "Z Abs-Rel (full circle)"}
#: Column order and headers of the depth metrics (the paper's four first).
METRICS = {
    "abs_rel": "Abs-Rel",
    "sq_rel": "Sq-Rel",
    "rmse": "RMSE",
    "a1": "δ<1.25",
    "a2": "δ<1.25²",
    "a3": "δ<1.25³",
    "rmse_log": "RMSE log",
}


def find_runs(root: Path) -> tuple[list[dict], list[Path]]:
    """The records under ``root`` and the Hydra job folders that have none."""
    records = []
    for path in sorted(root.rglob(RESULTS_FILE)):
        try:
            rec = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as err:
            print(f"collect: skipping unreadable {path}: {err}", file=sys.stderr)
            continue
        rec["_path"] = str(path)
        records.append(rec)
    done = {Path(r["_path"]).parent for r in records}
    missing = sorted(
        p.parent for p in root.rglob(".hydra") if p.is_dir() and p.parent not in done and p.parent != root
    )
    return records, missing


#: The learned lens's columns: per run the worst lens's value (the bars hold per lens).
LENS = {
    "ray_err_median_deg": "lens err median °",
    "ray_err_max_deg": "lens err max °",
    "principal_point_err": "principal point err (% of image)",
}


def experiment_key(rec: dict) -> str:
    """The row a run belongs to: its experiment, plus ``[<variant>]`` for a labelled variant of it
    (``report.variant``, e.g. the camera of the lens-recovery study) and ``@<schedule>`` when it ran at
    another schedule than the CPU-sized default (``schedule=paper``), so none average together."""
    name = rec.get("experiment") or rec.get("task_name") or Path(rec["_path"]).parent.name
    report = rec.get("report") or {}
    if report.get("variant"):
        name = f"{name}[{report['variant']}]"
    schedule = report.get("schedule")
    return name if schedule in (None, "cpu") else f"{name}@{schedule}"


def lens_error(rec: dict, key: str) -> float | None:
    """The worst lens's ``key`` camera error on the run's evaluation set (None without a learned lens)."""
    eval_set = (rec.get("report") or {}).get("eval_set", "sim")
    prefix, suffix = f"test/{eval_set}/camera/", f"/{key}"
    vals = [v for k, v in (rec.get("metrics") or {}).items() if k.startswith(prefix) and k.endswith(suffix)]
    if not vals:
        return None
    worst = max(float(v) for v in vals)
    return 100.0 * worst if key == "principal_point_err" else worst


def _mean_std(values: list[float]) -> tuple[float, float]:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return math.nan, math.nan
    std = statistics.stdev(values) if len(values) > 1 else math.nan
    return statistics.fmean(values), std


def aggregate(records: Iterable[dict]) -> list[dict]:
    """One row per experiment, in table order (``report.order``, then name)."""
    groups: dict[str, list[dict]] = {}
    for rec in records:
        groups.setdefault(experiment_key(rec), []).append(rec)
    rows = []
    for name, recs in groups.items():
        recs.sort(key=lambda r: (r.get("seed") is None, r.get("seed")))
        report = recs[0].get("report") or {}
        modes = {bool((r.get("report") or {}).get("median_scaled")) for r in recs}
        if len(modes) > 1:
            raise ValueError(f"collect: runs of {name} disagree on the evaluation mode (median_scaled)")
        row = {
            "experiment": name,
            "row": report.get("row") or name,
            "table": report.get("table"),
            "order": report.get("order"),
            "eval": "median-scaled" if modes.pop() else "raw",
            "eval_set": report.get("eval_set", "sim"),
            "seeds": [r.get("seed") for r in recs],
            "n": len(recs),
            "paper": report.get("paper") or {},
        }
        for m in METRICS:
            row[m] = _mean_std([(r.get("table_metrics") or {}).get(m) for r in recs])
        for view in SECONDARY:
            row[f"{view}_abs_rel"] = _mean_std(
                [((r.get("view_metrics") or {}).get(view) or {}).get("abs_rel") for r in recs]
            )
        for key in LENS:
            row[key] = _mean_std([lens_error(r, key) for r in recs])
        walls = [r.get("wall_s") for r in recs if r.get("wall_s") is not None]
        row["wall_s_mean"] = statistics.fmean(walls) if walls else math.nan
        row["wall_s_total"] = sum(walls) if walls else math.nan
        rows.append(row)
    rows.sort(key=lambda r: (r["order"] is None, r["order"] or 0, r["experiment"]))
    return rows


def reference_rows(records: Iterable[dict]) -> list[dict]:
    """The oracle and constant rows of each (evaluation set, mode) the runs report: computed by each
    run on its own test set through the same metric path (mean over the runs that carry them)."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for rec in records:
        report = rec.get("report") or {}
        mode = "median-scaled" if report.get("median_scaled") else "raw"
        for view, label in REFERENCES.items():
            metrics = (rec.get("view_metrics") or {}).get(view)
            if metrics:
                groups.setdefault((label, str(report.get("eval_set", "sim")), mode), []).append(rec)
    rows = []
    for (label, eval_set, mode), recs in sorted(groups.items()):
        view = next(v for v, lab in REFERENCES.items() if lab == label)
        row = {"row": label, "experiment": view, "eval": mode, "eval_set": eval_set, "n": len(recs)}
        for m in METRICS:
            row[m] = _mean_std([rec["view_metrics"][view].get(m) for rec in recs])
        for sec in SECONDARY:
            row[f"{sec}_abs_rel"] = (math.nan, math.nan)
        for key in LENS:
            row[key] = (0.0, math.nan) if view == "oracle" else (math.nan, math.nan)
        rows.append(row)
    return rows


def _fmt(mean: float, std: float) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.3f}" if not math.isfinite(std) else f"{mean:.3f} ± {std:.3f}"


def _fmt_time(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "–"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def markdown(rows: list[dict], missing: list[Path], root: Path, references: list[dict] | None = None) -> str:
    # The lens columns appear when a row learned a lens.
    lens_keys = [k for k in LENS if any(math.isfinite(r[k][0]) for r in rows)]
    heads = [
        "Method",
        "experiment",
        "eval",
        *METRICS.values(),
        *SECONDARY.values(),
        *(LENS[k] for k in lens_keys),
        "seeds",
        "wall / run",
        "paper Abs-Rel",
    ]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in references or []:
        lines.append(
            "| "
            + " | ".join(
                [
                    f"*{r['row']}*",
                    f"*{r['experiment']}*",
                    f"{r['eval']} ({r['eval_set']})",
                    *(_fmt(*r[m]) for m in METRICS),
                    *("–" for _ in SECONDARY),
                    *(_fmt(*r[k]) for k in lens_keys),
                    f"(n={r['n']})",
                    "–",
                    "–",
                ]
            )
            + " |"
        )
    for r in rows:
        seeds = ", ".join(str(s) for s in r["seeds"])
        paper = r["paper"].get("abs_rel")
        lines.append(
            "| "
            + " | ".join(
                [
                    r["row"],
                    f"`{r['experiment']}`",
                    f"{r['eval']} ({r['eval_set']})",
                    *(_fmt(*r[m]) for m in METRICS),
                    *(_fmt(*r[f"{v}_abs_rel"]) for v in SECONDARY),
                    *(_fmt(*r[k]) for k in lens_keys),
                    f"{seeds} (n={r['n']})",
                    _fmt_time(r["wall_s_mean"]),
                    "–" if paper is None else f"{paper:.3f}",
                ]
            )
            + " |"
        )
    notes = [
        "",
        f"Collected from `{root}`: mean ± std (sample std) over seeds. Each row shows its own evaluation "
        "mode: raw metrics, or median scaling per image (the paper's † rows). The depth metrics are on "
        "range (distance along the ray) where the set has the true camera; the Z columns are secondary. "
        "The italic reference rows are computed on the same test set through the same metric path: "
        "the oracle (what a perfect network scores) and a constant prediction (what no learning scores).",
    ]
    if lens_keys:
        notes.append(
            "Lens columns: the learned camera's mean over the test set against the simulator's true lens, "
            "the worse of the two lenses per run (ray-angle error over the true lens's image circle up to "
            "90°; principal point as % of the image size). Rows with the known lens show the fit error of "
            "the true lens in the model (about 0.01°); '–': no camera to compare."
        )
    if missing:
        notes.append(f"Missing results ({len(missing)} runs without results.json):")
        notes += [f"- `{p}`" for p in missing]
    return "\n".join(lines + notes) + "\n"


def write_csv(rows: list[dict], path: Path) -> None:
    fields = ["row", "experiment", "eval", "eval_set", "n", "seeds"]
    for m in METRICS:
        fields += [f"{m}_mean", f"{m}_std"]
    fields += [f"{k}_{s}" for k in LENS for s in ("mean", "std")]
    fields += ["wall_s_mean", "wall_s_total", *(f"paper_{m}" for m in METRICS)]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            out = {k: r[k] for k in ("row", "experiment", "eval", "eval_set", "n")}
            out["seeds"] = " ".join(str(s) for s in r["seeds"])
            for m in METRICS:
                out[f"{m}_mean"], out[f"{m}_std"] = r[m]
            for k in LENS:
                out[f"{k}_mean"], out[f"{k}_std"] = r[k]
            out["wall_s_mean"], out["wall_s_total"] = r["wall_s_mean"], r["wall_s_total"]
            for m in METRICS:
                out[f"paper_{m}"] = r["paper"].get(m, "")
            w.writerow(out)


def write_runs_csv(records: list[dict], path: Path) -> None:
    fields = ["experiment", "row", "seed", "eval", *METRICS, *LENS, "wall_s", "path"]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for rec in sorted(records, key=lambda r: (experiment_key(r), str(r.get("seed")))):
            report = rec.get("report") or {}
            tm = rec.get("table_metrics") or {}
            w.writerow(
                {
                    "experiment": experiment_key(rec),
                    "row": report.get("row"),
                    "seed": rec.get("seed"),
                    "eval": "median-scaled" if report.get("median_scaled") else "raw",
                    **{m: tm.get(m, "") for m in METRICS},
                    **{k: lens_error(rec, k) for k in LENS},
                    "wall_s": rec.get("wall_s"),
                    "path": rec["_path"],
                }
            )


def collect(root: Path, out: Path, name: str = "table1") -> dict[str, Path]:
    """Write the table files; returns their paths."""
    records, missing = find_runs(root)
    if not records:
        raise SystemExit(f"collect: no {RESULTS_FILE} under {root}")
    rows = aggregate(records)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / f"{name}.md", "csv": out / f"{name}.csv", "runs": out / f"{name}_runs.csv"}
    paths["md"].write_text(markdown(rows, missing, root, reference_rows(records)))
    write_csv(rows, paths["csv"])
    write_runs_csv(records, paths["runs"])
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("root", type=Path, help="a Hydra multirun folder (or any folder of runs)")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: the multirun folder)")
    ap.add_argument("--name", default="table1", help="file name stem (default: table1)")
    args = ap.parse_args(argv)
    paths = collect(args.root, args.out or args.root, args.name)
    print(paths["md"].read_text(), end="")
    print(f"wrote {paths['md']}, {paths['csv']}, {paths['runs']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
