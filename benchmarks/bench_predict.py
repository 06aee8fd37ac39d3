"""Prediction throughput for 256x128 spherical images (two 128x128 lenses): eager vs exported.

    python benchmarks/bench_predict.py [--ckpt last.ckpt] [--threads 1 2] [--batch 1 4] [--flip on off]

Every variant computes the outputs of :class:`depth360.inference.Depth360Deploy` (depth, the camera
parameters and the back-projected points of both lenses) from a ``(B, 3, 128, 256)`` batch:

* ``eager``: the module in ``torch.inference_mode``, NCHW;
* ``eager+cl``: channels-last weights and input (what ``python -m depth360.predict`` runs);
* ``torchscript``: ``torch.jit.trace`` of the channels-last module, frozen (conv-bn folded, constant
  weights), saved, loaded and passed through ``torch.jit.optimize_for_inference`` (oneDNN fusions);
* ``onnxruntime``: the ONNX export in onnxruntime (all graph optimisations, no thread spinning);
  skipped when onnxruntime is not installed;
* ``onnxruntime-int8``: the same export with its convolutions quantized to int8
  (``python -m depth360.export format=onnx quantize=int8``; the camera head and the camera model stay
  float), calibrated on ``--calibration`` frames (a folder of spherical images or a video) or, without
  it, on the benchmark's noise batches (the speed does not depend on the ranges; the printed depth
  difference does). Not in the default ``--variants``.

``--flip on`` is the evaluation's camera (the mean of an image's and its mirror image's camera: one
more encoder pass per lens image); ``off`` predicts the camera from the image alone. Both concern the
paper's per-image head (``--camera learned``, the default here); the default job's global lens
(``--camera learned_global``) does not depend on the image, so it costs no encoder pass either way.
Exports are checked against the eager module first (max abs differences printed).

Reported per variant: images/s of wall-clock time (spherical images, two lens images each) and images
per CPU-second of this process (``time.process_time``), which stays meaningful on a shared machine: on
two dedicated cores the wall rate can approach ``threads x`` the per-CPU-second rate, no more. The
target is >= 45 images/s exported on 2 CPU cores with the flip-averaged camera. Also printed: the
machine's load average and its SGEMM rate (the compute the convolutions can hope for). Without
``--ckpt`` a randomly initialised 128x128 model is used: the throughput does not depend on the weights.

Set ``OMP_WAIT_POLICY=PASSIVE`` on an oversubscribed machine: spinning OpenMP threads that get
descheduled make 2-thread torch runs several times slower than 1-thread ones.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from depth360.export import (
    calibration_batches,
    export_onnx,
    export_torchscript,
    load_torchscript,
    onnx_session,
    quantize_int8,
    relative_depth_differences,
    run_onnx,
)
from depth360.inference import Depth360Deploy, load_model, output_differences, reference_outputs
from depth360.module import Depth360Module

TARGET = 45.0  # images/s exported on 2 cores, flip-averaged camera


def timed(fn, batch: int, iters: int, warmup: int) -> tuple[float, float]:
    """``(images per wall second, images per CPU second)`` of ``fn()`` over ``iters`` calls."""
    for _ in range(warmup):
        fn()
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(iters):
        fn()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return batch * iters / wall, batch * iters / max(cpu, 1e-9)


def sgemm_rate(threads: int) -> float:
    torch.set_num_threads(threads)
    a = torch.rand(2048, 2048)
    a @ a
    start = time.perf_counter()
    for _ in range(4):
        a @ a
    return 4 * 2 * 2048**3 / (time.perf_counter() - start) / 1e9


def build_model(args) -> Depth360Module:
    if args.ckpt:
        return load_model(args.ckpt)
    torch.manual_seed(0)
    return Depth360Module(lens_size=(args.lens, args.lens), camera={"model": args.camera}).eval()


def image_gflops(model: Depth360Module, x: torch.Tensor) -> float:
    with torch.inference_mode(), FlopCounterMode(display=False) as counter:
        Depth360Deploy(model)(x[:1])
    return counter.get_total_flops() / 1e9


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ckpt", default=None, help="checkpoint (default: a random 128x128 model)")
    p.add_argument("--lens", type=int, default=128, help="lens size without --ckpt (128: 256x128 images)")
    p.add_argument(
        "--camera",
        default="learned",
        choices=["learned", "learned_global"],
        help="camera without --ckpt: the paper's per-image head, or the default job's global lens",
    )
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--batch", type=int, nargs="+", default=[1, 4])
    p.add_argument("--flip", nargs="+", choices=["on", "off"], default=["on", "off"])
    p.add_argument("--iters", type=int, default=4)
    p.add_argument("--warmup", type=int, default=2)
    p.add_argument("--variants", nargs="+", default=["eager", "eager+cl", "torchscript", "onnxruntime"])
    p.add_argument(
        "--calibration", default=None, help="frames for onnxruntime-int8's calibration (folder or video)"
    )
    p.add_argument("--calibration-count", type=int, default=16)
    args = p.parse_args(argv)
    warnings.filterwarnings("ignore", category=FutureWarning)  # torch.jit's deprecation notices

    model = build_model(args)
    h, w = model.lens_size
    try:
        import onnxruntime

        ort_version = onnxruntime.__version__
    except ImportError:
        ort_version = None
    print(
        f"depth360 predict benchmark: {model.n_lenses} x {h}x{w} lenses ({model.n_lenses * w}x{h} images); "
        f"torch {torch.__version__}, onnxruntime {ort_version or 'not installed'}; {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}, OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', 'unset')}"
    )
    print("SGEMM 2048: " + ", ".join(f"{t} thread(s) {sgemm_rate(t):.0f} GFLOP/s" for t in args.threads))
    rows: list[dict] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench_predict_"))
    for flip in args.flip:
        model.camera_cfg.flip_average_at_eval = flip == "on"
        for batch in args.batch:
            x = torch.rand(batch, 3, h, model.n_lenses * w, generator=torch.Generator().manual_seed(0))
            gflops = image_gflops(model, x)
            ref = reference_outputs(model, x)
            names = Depth360Deploy(model).output_names
            runners = {}
            if "eager" in args.variants:
                nchw = Depth360Deploy(model).eval()

                def eager(m=nchw, x=x):
                    with torch.inference_mode():
                        return m(x)

                runners["eager"] = eager
            cl_model = Depth360Deploy(model).eval().to(memory_format=torch.channels_last)
            xc = x.contiguous(memory_format=torch.channels_last)
            if "eager+cl" in args.variants:

                def eager_cl(m=cl_model, x=xc):
                    with torch.inference_mode():
                        return m(x)

                runners["eager+cl"] = eager_cl
            if "torchscript" in args.variants:
                path = tmp / f"m_{flip}_{batch}.pt"
                torch.jit.save(export_torchscript(cl_model, xc, optimize=True), str(path))
                ts = load_torchscript(path, optimize=True)
                with torch.no_grad():
                    diff = output_differences(ref, dict(zip(names, ts(xc))))
                print(f"  torchscript flip={flip} batch={batch}: max abs diff {fmt(diff)}")

                def script(m=ts, x=xc):
                    with torch.no_grad():
                        return m(x)

                runners["torchscript"] = script
            model.to(memory_format=torch.contiguous_format)
            sessions: dict[str, Path] = {}
            int8 = "onnxruntime-int8" in args.variants
            if ("onnxruntime" in args.variants or int8) and ort_version:
                onnx_path = tmp / f"m_{flip}_{batch}.onnx"
                export_onnx(Depth360Deploy(model).eval(), x, onnx_path)
                if "onnxruntime" in args.variants:
                    sessions["onnxruntime"] = onnx_path
                if int8:
                    frames = (
                        calibration_batches(Path(args.calibration), model, batch, args.calibration_count)
                        if args.calibration
                        else noise_batches(x)
                    )
                    sessions["onnxruntime-int8"] = tmp / f"m_{flip}_{batch}.int8.onnx"
                    quantize_int8(onnx_path, sessions["onnxruntime-int8"], frames)
                    if args.calibration:  # check on a real batch, not on noise
                        x = torch.from_numpy(frames[0])
                        ref = reference_outputs(model, x)
            for threads in args.threads:
                torch.set_num_threads(threads)
                for name, fn in runners.items():
                    rows.append(dict(v=name, flip=flip, b=batch, t=threads, gf=gflops))
                    rows[-1]["wall"], rows[-1]["cpu"] = timed(fn, batch, args.iters, args.warmup)
                for variant, path in sessions.items():
                    sess = onnx_session(path, threads=threads, spinning=False)
                    if threads == args.threads[0]:
                        got = dict(zip(names, run_onnx(sess, x)))
                        diff = output_differences(ref, got)
                        note = ""
                        if variant.endswith("int8"):
                            rel = relative_depth_differences(ref["depth"], got["depth"], ref["valid"].bool())
                            note = f"; depth rel. difference median {rel['median']:.2%}, p95 {rel['p95']:.2%}"
                        print(f"  {variant} flip={flip} batch={batch}: max abs diff {fmt(diff)}{note}")

                    def ort_run(s=sess, x=x):
                        return run_onnx(s, x)

                    rows.append(dict(v=variant, flip=flip, b=batch, t=threads, gf=gflops))
                    rows[-1]["wall"], rows[-1]["cpu"] = timed(ort_run, batch, args.iters, args.warmup)
                print(
                    f"  measured flip={flip} batch={batch} threads={threads} (load {os.getloadavg()[0]:.1f})"
                )
    print("\n| variant | flip avg | batch | threads | GFLOP/image | images/s | vs eager | images/CPU-s |")
    print("|---|---|---|---|---|---|---|---|")
    base = {(r["flip"], r["b"], r["t"]): r["wall"] for r in rows if r["v"] == "eager"}
    for r in rows:
        key = (r["flip"], r["b"], r["t"])
        ratio = f"{r['wall'] / base[key]:.2f}x" if key in base else "–"  # eager not measured
        print(
            f"| {r['v']} | {r['flip']} | {r['b']} | {r['t']} | {r['gf']:.2f} | {r['wall']:.1f} "
            f"| {ratio} | {r['cpu']:.1f} |"
        )
    exported = [r for r in rows if r["v"] in ("torchscript", "onnxruntime", "onnxruntime-int8")]
    if exported:
        best = max(exported, key=lambda r: r["wall"])
        verdict = "meets" if best["wall"] >= TARGET else "misses"
        print(
            f"\nbest exported: {best['v']} flip={best['flip']} batch={best['b']} threads={best['t']}: "
            f"{best['wall']:.1f} images/s ({verdict} the {TARGET:.0f} images/s target; "
            f"{best['cpu']:.1f} images per CPU-second, load average {os.getloadavg()[0]:.1f})"
        )
    return 0


def noise_batches(x: torch.Tensor) -> list:
    return [torch.rand(x.shape, generator=torch.Generator().manual_seed(i)).numpy() for i in (1, 2)]


def fmt(diff: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.1e}" for k, v in diff.items())


if __name__ == "__main__":
    sys.exit(main())
