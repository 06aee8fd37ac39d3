"""``python -m depth360.export ckpt=<file> format=torchscript|onnx out=<file>``: the deployable model.

The exported graph is :class:`depth360.inference.Depth360Deploy`: the spherical image
``(B, 3, h, L w)`` in [0, 1] -> ``depth (B, L, h, w)`` metres, ``points (B, L, 3, h, w)`` (each lens's
pixels back-projected with its predicted camera, lens frame), ``valid (B, L, h, w)`` and the camera
parameters (axisymmetric: ``b, h (B, L, N_b + 1)``, ``r, o (B, L, 2)``). Every export is checked
against the eager module (:meth:`Depth360Module.predict_eval`) on the same input: the max abs
difference of each output is reported and must stay below ``tolerance``.

* TorchScript: ``torch.jit.trace``, then ``torch.jit.freeze`` (conv-bn folding, constant weights) when
  ``optimize=true``; :func:`load_torchscript` adds ``torch.jit.optimize_for_inference`` (oneDNN
  fusions) on load, and the check covers both the saved and the optimised module. Metadata in the
  archive's ``extra/depth360.json``.
* ONNX: ``torch.onnx.export`` (the dynamo exporter). ONNX has no ``searchsorted``: the surface lookup of
  the axisymmetric camera is translated to ``ReduceSum(Less(breakpoints, w))``, which is the same index
  (the number of breakpoints below each radius) and keeps the ``active`` lookup's exact arithmetic; if
  that translation fails the paper's ``min`` lookup (the same values) is exported instead and the report
  says so. Checked with onnxruntime when it is installed.

The batch size is fixed at export (``batch_size``, recorded in the report's input shape): the camera
model's pixel grid is built for it, and another batch size fails in the graph's first camera op.
A ``<out>.json`` beside the file records the inputs, outputs, lens size, depth range, lookup and the
measured differences. ``points`` are compared as unit directions (their Z is the depth, compared as
``depth``); ``points_rel``, reported but not asserted, is the difference relative to ``max(1, |p|)``,
which the rim's ``|p| = Z / cos(theta)`` makes ill-conditioned (see
:func:`depth360.inference.output_differences`).
"""

from __future__ import annotations

import json
import logging
import time
import warnings
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from depth360.data.io import read_image
from depth360.inference import (
    CONF_DIR,
    Depth360Deploy,
    check_aspect,
    checkpoint_path,
    lenses_to_spherical,
    load_model,
    output_differences,
    reference_outputs,
    spherical_to_lenses,
)

log = logging.getLogger(__name__)

FORMATS = ("torchscript", "onnx")
SUFFIX = {"torchscript": ".pt", "onnx": ".onnx"}


# ---------------------------------------------------------------------------------------- TorchScript
def export_torchscript(
    wrapper: Depth360Deploy, example: torch.Tensor, *, optimize: bool = True
) -> torch.jit.ScriptModule:
    """Trace ``wrapper`` on ``example``; freeze it when ``optimize`` (constant weights, conv-bn folding).

    The frozen module is what is saved: :func:`torch.jit.optimize_for_inference`'s oneDNN-prepacked
    graph does not survive ``torch.jit.save``/``load``, so :func:`load_torchscript` applies it on load.
    """
    wrapper = wrapper.eval()
    with torch.no_grad(), warnings.catch_warnings():
        # The shape checks of the networks and cameras run once at trace time, as intended.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        traced = torch.jit.trace(wrapper, (example,), check_trace=False, strict=False)
    return torch.jit.freeze(traced.eval()) if optimize else traced


def load_torchscript(path: str | Path, *, optimize: bool = True) -> torch.jit.ScriptModule:
    """A saved export, optimised for CPU inference (``torch.jit.optimize_for_inference``) when asked."""
    module = torch.jit.load(str(path), map_location="cpu").eval()
    return torch.jit.optimize_for_inference(module) if optimize else module


def run_torchscript(module: torch.jit.ScriptModule, image: torch.Tensor) -> tuple[torch.Tensor, ...]:
    with torch.no_grad():
        return tuple(module(image))


# ---------------------------------------------------------------------------------------- ONNX
def _onnx_searchsorted():
    """An onnxscript translation of ``aten::searchsorted`` (left side, batched 2-D): for each value the
    number of sorted entries strictly below it, exactly torch's index."""
    from onnxscript import INT64
    from onnxscript import opset18 as op

    def searchsorted(
        sorted_sequence, values, out_int32: bool = False, right: bool = False, side=None, sorter=None
    ):
        below = op.Less(op.Unsqueeze(sorted_sequence, [-2]), op.Unsqueeze(values, [-1]))
        return op.ReduceSum(op.Cast(below, to=INT64.dtype), [-1], keepdims=0)

    return searchsorted


def export_onnx(
    wrapper: Depth360Deploy, example: torch.Tensor, path: Path, *, opset: int = 18
) -> dict[str, Any]:
    """Export ``wrapper`` to ``path``; returns ``{"lookup": ..., "notes": [...]}``.

    Falls back to the ``min`` lookup when the ``active`` lookup's searchsorted cannot be translated.
    """
    notes: list[str] = []
    for name in ("onnx_ir", "onnxscript"):  # one INFO line per deduplicated initializer otherwise
        logging.getLogger(name).setLevel(logging.WARNING)
    table = {}
    try:
        table = {torch.ops.aten.searchsorted.Tensor: _onnx_searchsorted()}
    except ImportError as exc:  # onnxscript is a dependency of the dynamo exporter itself
        notes.append(f"no onnxscript translation of searchsorted ({exc})")
    attempts = [wrapper.lookup] + (["min"] if wrapper.lookup != "min" else [])
    last: Exception | None = None
    for lookup in attempts:
        wrapper.lookup = lookup
        try:
            torch.onnx.export(
                wrapper.eval(),
                (example,),
                str(path),
                input_names=["image"],
                output_names=wrapper.output_names,
                opset_version=opset,
                dynamo=True,
                external_data=False,
                custom_translation_table=table,
                optimize=True,
                verbose=False,
            )
            return {"lookup": lookup, "notes": notes}
        except Exception as exc:  # the exporter raises many types; try the reference lookup next
            last = exc
            notes.append(f"lookup={lookup}: export failed ({type(exc).__name__}: {str(exc)[:300]})")
            log.warning("ONNX export with lookup=%s failed: %s", lookup, exc)
    raise RuntimeError("format=onnx: export failed; " + "; ".join(notes)) from last


def onnx_session(path: Path, threads: int | None = None, level: str = "all", spinning: bool = True):
    """An onnxruntime CPU session with graph optimisations (``level``: basic, extended, all).

    ``spinning=False`` stops idle worker threads from busy-waiting, which is faster on a shared,
    oversubscribed CPU (and slightly slower on an idle one)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.graph_optimization_level = {
        "basic": ort.GraphOptimizationLevel.ORT_ENABLE_BASIC,
        "extended": ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED,
        "all": ort.GraphOptimizationLevel.ORT_ENABLE_ALL,
    }[level]
    if threads:
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.add_session_config_entry("session.intra_op.allow_spinning", "1" if spinning else "0")
    return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])


def run_onnx(session, image: torch.Tensor) -> tuple[np.ndarray, ...]:
    name = session.get_inputs()[0].name
    return tuple(session.run(None, {name: image.cpu().numpy().astype(np.float32)}))


# ---------------------------------------------------------------------------------------- the tool
def example_input(model, cfg: DictConfig) -> torch.Tensor:
    """The check's input: ``sample`` (an image file, repeated over the batch) or seeded noise."""
    batch = int(cfg.batch_size)
    if batch < 1:
        raise ValueError(f"batch_size: expected >= 1, got {batch}")
    if cfg.get("sample"):
        path = Path(str(cfg.sample)).expanduser()
        image = read_image(path)
        check_aspect(image.shape, model, f"sample: {path}")
        spherical = lenses_to_spherical(spherical_to_lenses(image, model))
        return spherical.unsqueeze(0).repeat(batch, 1, 1, 1).contiguous()
    gen = torch.Generator().manual_seed(int(cfg.seed))
    h, w = model.lens_size
    return torch.rand(batch, 3, h, model.n_lenses * w, generator=gen)


def run(cfg: DictConfig) -> dict[str, Any]:
    """Export and check as configured; returns the report (also written to ``<out>.json``)."""
    fmt = str(cfg.format)
    if fmt not in FORMATS:
        raise ValueError(f"format: expected one of {list(FORMATS)}, got {fmt!r}")
    ckpt = checkpoint_path(cfg.ckpt)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    flip = cfg.get("flip_average")
    model = load_model(ckpt, camera={"flip_average_at_eval": None if flip is None else bool(flip)})
    out = Path(str(cfg.out)).expanduser() if cfg.get("out") else ckpt.with_suffix(SUFFIX[fmt])
    out.parent.mkdir(parents=True, exist_ok=True)
    wrapper = Depth360Deploy(model, lookup=cfg.get("lookup")).eval()
    example = example_input(model, cfg)
    start = time.time()
    report: dict[str, Any] = {
        "format": fmt,
        "file": str(out),
        "checkpoint": str(ckpt),
        "input": {"name": "image", "shape": list(example.shape), "range": [0.0, 1.0], "layout": "front|back"},
        "outputs": list(wrapper.output_names),
        "lens_size": list(model.lens_size),
        "n_lenses": model.n_lenses,
        "min_depth": model.min_depth,
        "max_depth": model.max_depth,
        "camera_model": wrapper.camera_model,
        "flip_average": wrapper.flip_average,
        "rig": {
            "h_cam": model.rig.h_cam,
            "l_cam": model.rig.l_cam,
            "back_offset": list(model.rig.back_offset),
        },
        "tolerance": float(cfg.tolerance),
        "notes": [],
    }
    optimized = None
    if fmt == "torchscript":
        report["optimized"] = bool(cfg.optimize)
        scripted = export_torchscript(wrapper, example, optimize=bool(cfg.optimize))
        report["lookup"] = wrapper.lookup
        extra = {"depth360.json": json.dumps({k: v for k, v in report.items() if k != "notes"})}
        torch.jit.save(scripted, str(out), _extra_files=extra)
        outputs = run_torchscript(load_torchscript(out, optimize=False), example)
        if cfg.optimize:  # what a deployment runs: the loaded file, optimised for inference
            optimized = run_torchscript(load_torchscript(out, optimize=True), example)
    else:
        info = export_onnx(wrapper, example, out, opset=int(cfg.opset))
        report["lookup"] = info["lookup"]
        report["notes"] += info["notes"]
        report["opset"] = int(cfg.opset)
        try:
            session = onnx_session(out, cfg.get("threads"))
        except ImportError:
            session = None
            report["notes"].append("onnxruntime is not installed: the ONNX file was not run")
        outputs = run_onnx(session, example) if session is not None else None
    report["export_s"] = round(time.time() - start, 2)
    if outputs is not None and cfg.check:
        reference = reference_outputs(model, example)
        if len(outputs) != len(wrapper.output_names):
            raise RuntimeError(
                f"format={fmt}: the export returns {len(outputs)} outputs, expected {wrapper.output_names}"
            )
        diffs = output_differences(reference, dict(zip(wrapper.output_names, outputs)))
        if optimized is not None:
            opt = output_differences(reference, dict(zip(wrapper.output_names, optimized)))
            report["max_abs_diff_saved"] = diffs
            diffs = {k: max(v, opt[k]) for k, v in diffs.items()}
        report["max_abs_diff"] = diffs
        bad = {k: v for k, v in diffs.items() if v > report["tolerance"] and k != "points_rel"}
        print(
            f"depth360.export: {fmt} -> {out}\n  lookup={report['lookup']}  max abs diff vs eager: "
            + ", ".join(f"{k} {v:.2e}" for k, v in diffs.items())
        )
        if bad:
            Path(str(out) + ".json").write_text(json.dumps(report, indent=2))
            raise RuntimeError(
                f"format={fmt}: the export differs from the eager model beyond tolerance "
                f"{report['tolerance']:g}: " + ", ".join(f"{k} {v:.3g}" for k, v in bad.items())
            )
    else:
        print(f"depth360.export: {fmt} -> {out} (not checked)")
    Path(str(out) + ".json").write_text(json.dumps(report, indent=2))
    return report


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="export")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
