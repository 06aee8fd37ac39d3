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

from depth360.data.io import DataError, read_image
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


def load_torchscript(
    path: str | Path, *, optimize: bool = True, extra_files: dict[str, Any] | None = None
) -> torch.jit.ScriptModule:
    """A saved export, optimised for CPU inference (``torch.jit.optimize_for_inference``) when asked;
    ``extra_files`` (name -> "") is filled with the archive's extra files (``depth360.json``)."""
    kwargs = {} if extra_files is None else {"_extra_files": extra_files}
    module = torch.jit.load(str(path), map_location="cpu", **kwargs).eval()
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


# ---------------------------------------------------------------------------------------- int8
# The camera head's convs stay in float: the lens is a handful of numbers that every back-projected
# point depends on, and the head is about 2 % of the graph's arithmetic (its maps are 4x4 and smaller).
FLOAT_PREFIXES = ("camera.",)


def calibration_batches(source: Path, model, batch: int, count: int, frame_step: int = 1) -> list[np.ndarray]:
    """``count`` frames of ``source`` (an image, a folder of images or a video) as ``(batch, 3, h, L w)``
    float32 arrays in the export's input layout: the activation ranges of the int8 graph come from
    them. A frame that cannot be read is an error naming it (a calibration set is never thinned
    silently); the last batch is padded by repeating its frames."""
    from depth360.predict import input_kind, iter_frames

    if count < 1:
        raise ValueError(f"calibration.count: expected >= 1, got {count}")
    _, frames = iter_frames(source, input_kind(source), frame_step=frame_step, max_frames=count)
    images = []
    for frame in frames:
        if frame.image is None:
            raise DataError(f"calibration.input: {frame.error}")
        check_aspect(frame.image.shape, model, f"calibration.input: {source} ({frame.name})")
        images.append(lenses_to_spherical(spherical_to_lenses(frame.image, model)).numpy())
    out = []
    for start in range(0, len(images), batch):
        chunk = images[start : start + batch]
        chunk += [chunk[i % len(chunk)] for i in range(batch - len(chunk))]
        out.append(np.stack(chunk).astype(np.float32))
    return out


def quantize_int8(fp32: Path, out: Path, batches: list[np.ndarray]) -> dict[str, Any]:
    """Static int8 quantization of the convolutions of the ONNX file ``fp32`` into ``out``.

    onnxruntime's QDQ format: weights int8 per output channel, activations uint8 with ranges from the
    calibration ``batches`` (min-max), every Conv except those of :data:`FLOAT_PREFIXES`; the rest of
    the graph (the camera model, the back-projection) stays in float. Returns what was quantized.
    """
    import onnx
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static

    graph = onnx.load(str(fp32), load_external_data=False).graph
    name = graph.input[0].name
    convs = [n for n in graph.node if n.op_type == "Conv"]
    keep_float = [n.name for n in convs if n.input[1].startswith(FLOAT_PREFIXES)]

    class Frames(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter(batches)

        def get_next(self) -> dict[str, np.ndarray] | None:
            x = next(self._it, None)
            return None if x is None else {name: x}

    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # the quantizer's generic pre-processing hint on the root logger
    try:
        quantize_static(
            str(fp32),
            str(out),
            Frames(),
            quant_format=QuantFormat.QDQ,
            op_types_to_quantize=["Conv"],
            nodes_to_exclude=keep_float,
            per_channel=True,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
        )
    finally:
        root.setLevel(level)
    return {
        "scheme": "int8 QDQ: Conv weights per channel (int8), activations uint8 (min-max calibration)",
        "convs_int8": len(convs) - len(keep_float),
        "convs_float": len(keep_float),
        "calibration_frames": int(sum(len(b) for b in batches)),
    }


def relative_depth_differences(reference: torch.Tensor, depth: np.ndarray, valid: torch.Tensor) -> dict:
    """Median and 95th percentile of ``|d - d_ref| / d_ref`` over the reference's valid pixels."""
    ref = reference[valid]
    rel = (torch.as_tensor(depth)[valid] - ref).abs() / ref.clamp_min(1e-6)
    if rel.numel() == 0:
        return {"median": 0.0, "p95": 0.0}
    q = torch.quantile(rel.double()[:: max(1, rel.numel() // 1_000_000)], torch.tensor([0.5, 0.95]).double())
    return {"median": float(q[0]), "p95": float(q[1])}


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
    quantize = cfg.get("quantize")
    if quantize not in (None, "int8"):
        raise ValueError(f"quantize: expected null or 'int8', got {quantize!r}")
    if quantize and fmt != "onnx":
        raise ValueError(f"quantize=int8: needs format=onnx (onnxruntime's int8 kernels), got format={fmt}")
    flip = cfg.get("flip_average")
    model = load_model(ckpt, camera={"flip_average_at_eval": None if flip is None else bool(flip)})
    out = Path(str(cfg.out)).expanduser() if cfg.get("out") else ckpt.with_suffix(SUFFIX[fmt])
    out.parent.mkdir(parents=True, exist_ok=True)
    wrapper = Depth360Deploy(model, lookup=cfg.get("lookup")).eval()
    calibration = None
    if quantize:
        source = cfg.calibration.get("input")
        if not source:
            raise ValueError(
                "quantize=int8: calibration.input: expected spherical images of the deployment (an image "
                "folder or a video); the int8 activation ranges are measured on them"
            )
        calibration = calibration_batches(
            Path(str(source)).expanduser(),
            model,
            int(cfg.batch_size),
            int(cfg.calibration.count),
            int(cfg.calibration.frame_step),
        )
    # Without a sample, an int8 export is checked on real frames (its calibration's first batch).
    use_frames = calibration is not None and not cfg.get("sample")
    example = torch.from_numpy(calibration[0]) if use_frames else example_input(model, cfg)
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
        float_out = out.with_name(out.stem + ".fp32" + out.suffix) if quantize else out
        info = export_onnx(wrapper, example, float_out, opset=int(cfg.opset))
        report["lookup"] = info["lookup"]
        report["notes"] += info["notes"]
        report["opset"] = int(cfg.opset)
        if calibration is not None:
            report["quantize"] = {**quantize_int8(float_out, out, calibration), "float_file": str(float_out)}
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
        named = dict(zip(wrapper.output_names, outputs))
        if quantize:
            _check_quantized(report, reference, named, cfg.quantize_tolerance)
        else:
            diffs = output_differences(reference, named)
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


def _check_quantized(report: dict, reference: dict, outputs: dict, tolerance: DictConfig) -> None:
    """An int8 graph is checked against the float model by how far its depth moves (relative, over the
    valid pixels) and its camera outputs (max abs), not by float round-off."""
    depth = relative_depth_differences(reference["depth"], outputs["depth"], reference["valid"].bool())
    diffs = output_differences(reference, outputs)
    camera = {k: v for k, v in diffs.items() if k not in ("depth", "points", "points_rel", "valid")}
    report["quantize"].update(depth_rel_diff=depth, camera_max_abs_diff=camera, tolerance=dict(tolerance))
    print(
        f"depth360.export: onnx int8 -> {report['file']}\n  depth vs float: median {depth['median']:.2%}, "
        f"95th percentile {depth['p95']:.2%}; camera max abs diff: "
        + ", ".join(f"{k} {v:.2e}" for k, v in camera.items())
    )
    bad = []
    if depth["p95"] > float(tolerance.depth_p95):
        bad.append(f"depth's 95th-percentile relative difference {depth['p95']:.3g} > {tolerance.depth_p95}")
    bad += [f"{k} {v:.3g} > {tolerance.camera}" for k, v in camera.items() if v > float(tolerance.camera)]
    if bad:
        Path(report["file"] + ".json").write_text(json.dumps(report, indent=2))
        raise RuntimeError(
            "quantize=int8: the int8 graph differs from the float model beyond quantize_tolerance: "
            + "; ".join(bad)
            + " (calibrate on more frames of the deployment, or export without quantize)"
        )


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="export")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
