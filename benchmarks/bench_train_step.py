"""Benchmark: seconds per training step and peak memory, optionally against another commit.

Settings (``--setting``):

* ``full`` (default): the paper's step. 128 x 128 per lens, 12 real (A + one source B, both lenses)
  + 12 simulator samples, all terms of J, 4 scales, the learned camera. Also prints the share of the
  step spent in the camera model, measured by replaying the step's camera calls alone.
* ``monodepth2``: monodepth2's KITTI step on this module. 640 x 192, batch 12, one pinhole camera,
  frames 0 / -1 / +1, pose network, auto-masking, smoothness, 4 scales.
* ``default``: the step of ``make train`` (the default job): the ``full`` step at 64 x 64 per lens,
  4 real + 4 simulator samples.
* ``full_ladder``: the ``full`` step at the ladder's setting (``schedule=ladder``): 128 x 128 per
  lens, 4 real samples with a source on each side + 4 simulator samples; add ``--set
  loss.automask=true --set loss.image_scales=pyramid --set model.pose_input_scale=0.5`` for the
  schedule's loss and pose input.
* ``ladder``: the self-supervision ladder's rung-b step (docs/ladder.md): 128 x 128 per lens, batch
  4, two sources, known lens, pose network, auto-masking, J_pose.

Each measurement runs in its own process, so its peak resident memory (``ru_maxrss``) is its own.
``--compare <git-ref>`` runs the same measurement (this script, that commit's ``src/``, from a
temporary git worktree) in the same run and prints both and the ratios:

    python benchmarks/bench_train_step.py [--setting full|monodepth2|ladder|default] [--compare main]
        [--compare-set loss.checkpoint=true] [--compare-env NAME=VALUE] [--set loss.KEY=VALUE]
        [--repeats 3] [--threads N] [--device cpu]

``--compare-set`` measures this tree a second time with other loss, camera or model settings (e.g. activation
checkpointing, ``camera.model=learned_global`` in the ``ladder`` setting: rung d's step), in the same run;
``--compare-env`` measures it again with extra environment variables (e.g. ``GLIBC_TUNABLES=...``).
``--profile`` profiles one step of this tree instead (``torch.profiler``): the operators with the most
self time, and the convolutions' arithmetic rate (``torch.utils.flop_counter``) beside a matrix
product's in the same process, i.e. how far they are from what the core does at best.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

SETTINGS = {
    "full": {"size": (128, 128), "real": 12, "sim": 12, "lenses": 2, "sources": 1},
    "monodepth2": {"size": (192, 640), "real": 12, "sim": 0, "lenses": 1, "sources": 2},
    "ladder": {"size": (128, 128), "real": 4, "sim": 0, "lenses": 2, "sources": 2},
    "default": {"size": (64, 64), "real": 4, "sim": 4, "lenses": 2, "sources": 1},
    "full_ladder": {"size": (128, 128), "real": 4, "sim": 4, "lenses": 2, "sources": 2},
}


def synthetic_batch(b_real: int, b_sim: int, size, device: str, n_lenses: int = 2, n_src: int = 1) -> dict:
    import torch

    h, w = (size, size) if isinstance(size, int) else size
    g = torch.Generator().manual_seed(0)

    def rand(*shape):
        return torch.rand(*shape, generator=g).to(device)

    steps = torch.arange(-5, 6, dtype=torch.float32)
    foot = torch.stack([0.1 * steps, torch.zeros(11), torch.zeros(11)], -1)
    offsets = torch.tensor([-1, 1])[:n_src] if n_src <= 2 else torch.arange(1, n_src + 1)
    real = {
        "target": rand(b_real, n_lenses, 3, h, w),
        "sources": rand(b_real, n_src, n_lenses, 3, h, w),
        "mask": torch.ones(b_real, n_lenses, 1, h, w, dtype=torch.bool, device=device),
        "source_offsets": offsets.repeat(b_real, 1).to(device),
        "T_ref": torch.eye(4, device=device).repeat(b_real, n_src, 1, 1),
        "flipped": torch.zeros(b_real, dtype=torch.bool, device=device),
    }
    if n_lenses == 2:
        real["footprint_poses"] = foot.to(device).repeat(b_real, 1, 1)
        real["footprint_valid"] = torch.ones(b_real, 11, dtype=torch.bool, device=device)
    batch = {"real": real}
    if b_sim:
        batch["sim"] = {
            "image": rand(b_sim, 2, 3, h, w),
            "depth": 0.5 + 5 * rand(b_sim, 2, 1, h, w),
            "mask": torch.ones(b_sim, 2, 1, h, w, dtype=torch.bool, device=device),
            "flipped": torch.zeros(b_sim, dtype=torch.bool, device=device),
        }
    return batch


def make_module(setting: str, device: str, overrides: dict | None = None):
    """The module of a setting, built only from constructor arguments every version accepts (plus
    ``overrides``, ``--set loss.<key>=<value>`` / ``camera.<key>=<value>``, for this tree's variants)."""
    from depth360.module import Depth360Module

    s = SETTINGS[setting]
    overrides = dict(overrides or {})
    extra = dict(overrides.get("loss") or {})
    camera_extra = dict(overrides.get("camera") or {})
    model_extra = dict(overrides.get("model") or {})  # constructor arguments, e.g. checkpoint_pose
    if setting == "monodepth2":
        module = Depth360Module(
            lens_size=s["size"],
            n_lenses=1,
            camera={"model": "pinhole", "pinhole": (0.58, 1.92, 0.5, 0.5)},
            loss={"automask": True, "depth": False, "fcl": False, "lbl": False, "pose": False, **extra},
            **model_extra,
        )
    elif setting == "ladder":
        known = {
            "family": "equidistant",
            "fx": 0.591,
            "fy": 0.591,
            "cx": 0.0,
            "cy": 0.0,
            "fov_deg": 190.0,
            "k": [],
        }
        camera = camera_extra or {"model": "known", "known": {"front": known, "back": known}}
        module = Depth360Module(
            lens_size=s["size"],
            camera=camera,
            loss={"automask": True, "depth": False, "fcl": False, "lbl": False, "pose": True, **extra},
            **model_extra,
        )
    else:
        kw = {"loss": extra, **model_extra} if extra else dict(model_extra)
        if camera_extra:
            kw["camera"] = camera_extra
        module = Depth360Module(lens_size=s["size"], **kw)
    return module.to(device)


def camera_replay(module, b_real: int, size: int, device: str):
    """The camera-model work of one step of the ``full`` setting, alone (forward + backward)."""
    import torch

    from depth360.cameras import AxisymmetricCamera

    g = torch.Generator().manual_seed(1)
    params = torch.rand(2 * b_real, 2 * module.camera_cfg.n_segments + 4, generator=g).to(device)
    params.requires_grad_(True)
    depth = (0.5 + 5 * torch.rand(len(module.loss_cfg.scales), b_real, 2, 1, size, size, generator=g)).to(
        device
    )
    depth.requires_grad_(True)
    T = module.T_fb.expand(b_real, 4, 4)

    def run():
        p = params.view(b_real, 2, -1)
        cams = [AxisymmetricCamera.from_network(p[:, lens]) for lens in range(2)]
        rays = [c.rays(size, size)[0] for c in cams]
        loss = 0.0
        for s in range(depth.shape[0]):
            for a in range(2):
                q = rays[a] * depth[s, :, a]
                for beta in range(2):
                    pts = torch.einsum("bij,bjhw->bihw", T[:, :3, :3], q) + T[:, :3, 3, None, None]
                    grid, _ = cams[beta].project(pts)
                    loss = loss + grid.square().mean()
        loss.backward()
        params.grad = depth.grad = None

    return run


def prepared_step(setting: str, device: str, overrides: dict | None = None):
    """``(step, module)``: one optimiser step of the setting's module on a fixed synthetic batch, in a
    process prepared as this version's train.py prepares it."""
    import torch

    try:  # what this version's train.py does before its first step (versions without it: nothing)
        from depth360.utils.memory import reuse_freed_memory
    except ImportError:
        reuse_freed_memory = None
    if reuse_freed_memory is not None and os.environ.get("DEPTH360_BENCH_REUSE_MEMORY", "1") == "1":
        reuse_freed_memory()
    torch.manual_seed(0)
    s = SETTINGS[setting]
    module = make_module(setting, device, overrides)
    module.log = lambda *a, **k: None  # no trainer attached
    module.log_dict = lambda *a, **k: None
    module.train()
    opt = module.configure_optimizers()
    if isinstance(opt, dict):  # versions with a scheduler return Lightning's dict
        opt = opt["optimizer"]
    batch = synthetic_batch(s["real"], s["sim"], s["size"], device, s["lenses"], s["sources"])

    def step():
        opt.zero_grad(set_to_none=True)
        out = module.training_step(batch, 0)
        (out["loss"] if isinstance(out, dict) else out).backward()  # versions differ in what it returns
        opt.step()

    return step, module


def measure(setting: str, repeats: int, device: str, overrides: dict | None = None) -> dict:
    """One process's measurement: seconds per step (median), peak tensor memory of a step."""
    import torch

    from depth360.utils.profiling import peak_memory_bytes, time_call

    step, module = prepared_step(setting, device, overrides)
    s = SETTINGS[setting]
    out = {
        "seconds": time_call(step, repeats=repeats, device=device),
        "peak_tensor": peak_memory_bytes(step, device),
        "threads": torch.get_num_threads(),
    }
    if setting == "full":
        replay = camera_replay(module, s["real"], s["size"][0], device)
        out["camera_seconds"] = time_call(replay, repeats=repeats, device=device)
    return out


def profile_step(setting: str, device: str, overrides: dict | None = None, top: int = 12) -> None:
    """Print where one step's time goes: the top operators by self time, and the convolutions'
    GFLOP/s against a float32 matrix product's (``2048 x 2048``) measured in the same process."""
    import time

    import torch
    from torch.profiler import ProfilerActivity, profile
    from torch.utils.flop_counter import FlopCounterMode

    from depth360.utils.profiling import time_call

    step, _ = prepared_step(setting, device, overrides)
    step()
    with FlopCounterMode(display=False) as counter:
        step()
    flops = counter.get_flop_counts()["Global"]
    conv_flops = {"forward": 0, "backward": 0}
    for op, n in flops.items():
        name = str(op)
        if "convolution_backward" in name:
            conv_flops["backward"] += n
        elif "convolution" in name:
            conv_flops["forward"] += n
    start = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        step()
    wall = time.perf_counter() - start
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events) / 1e6
    conv_time = {"forward": 0.0, "backward": 0.0}
    for e in events:
        if e.key == "aten::convolution_backward":
            conv_time["backward"] += e.self_cpu_time_total / 1e6
        elif e.key in ("aten::mkldnn_convolution", "aten::_convolution", "aten::thnn_conv2d"):
            conv_time["forward"] += e.self_cpu_time_total / 1e6
    a, b = torch.randn(2048, 2048), torch.randn(2048, 2048)
    gemm = 2 * 2048**3 / time_call(lambda: a @ b, repeats=5)
    print(
        f"profile of one step, setting {setting}, threads {torch.get_num_threads()}: {wall:.2f} s "
        f"(profiled), operators' self time {total:.2f} s"
    )
    for e in sorted(events, key=lambda e: -e.self_cpu_time_total)[:top]:
        t = e.self_cpu_time_total / 1e6
        print(f"  {e.key:<40} {t:7.2f} s {100 * t / total:5.1f} %  {e.count:6d} calls")
    print(f"  matrix product (2048^2, float32) in this process: {gemm / 1e9:.1f} GFLOP/s")
    for part in ("forward", "backward"):
        t, n = conv_time[part], conv_flops[part]
        rate = n / t if t else float("nan")
        print(
            f"  convolutions, {part}: {t:.2f} s ({100 * t / total:.1f} %), {n / 1e9:.1f} GFLOP, "
            f"{rate / 1e9:.1f} GFLOP/s = {rate / gemm:.2f}x the matrix product"
        )
    rest = total - sum(conv_time.values())
    print(f"  everything but the convolutions: {rest:.2f} s ({100 * rest / total:.1f} %)")


def parse_sets(items: list[str]) -> dict:
    """``loss.<key>=<yaml value>`` / ``camera.<key>=<yaml value>`` / ``model.<key>=<yaml value>`` items ->
    ``{section: {key: value}}`` (a camera setting replaces the setting's camera; model keys are the
    module's constructor arguments, e.g. ``model.checkpoint_pose=true``)."""
    import yaml

    out: dict[str, dict] = {}
    for item in items:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not sep or not dot or section not in ("loss", "camera", "model"):
            raise SystemExit(
                "--set / --compare-set: expected loss.<key>=<value>, camera.<key>=<value> or "
                f"model.<key>=<value>, got {item!r}"
            )
        out.setdefault(section, {})[name] = yaml.safe_load(value)
    return out


def parse_env(items: list[str]) -> dict:
    """``NAME=VALUE`` items -> ``{NAME: VALUE}``."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"--compare-env: expected NAME=VALUE, got {item!r}")
        out[name] = value
    return out


def run_child(
    src: Path, args: argparse.Namespace, sets: list[str] = (), extra_env: dict | None = None
) -> dict:
    """:func:`measure` in a fresh process importing ``depth360`` from ``src`` (with ``extra_env`` added to
    its environment); it reports its own peak resident memory (``self_rss``), so each version's figure
    excludes the others'."""
    env = dict(os.environ, PYTHONPATH=str(src), **(extra_env or {}))
    if args.threads:
        env["OMP_NUM_THREADS"] = str(args.threads)
    cmd = [sys.executable, __file__, "--worker", "--setting", args.setting, "--repeats", str(args.repeats)]
    cmd += ["--device", args.device]
    for item in sets:
        cmd += ["--set", item]
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True, cwd=src.parent)
    if proc.returncode:
        raise RuntimeError(f"benchmark child for {src} failed with exit code {proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--setting", choices=sorted(SETTINGS), default="full")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=0, help="OMP threads per measurement (0: default)")
    parser.add_argument("--compare", metavar="GIT_REF", help="also measure this commit, in the same run")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="a loss, camera or model setting of this tree",
    )
    parser.add_argument(
        "--compare-set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="also measure this tree with these loss, camera or model settings, in the same run "
        "(e.g. loss.checkpoint=true, camera.model=learned_global)",
    )
    parser.add_argument(
        "--compare-env",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="also measure this tree with these environment variables, in the same run "
        "(e.g. DEPTH360_BENCH_REUSE_MEMORY=0 for the C library's allocator defaults)",
    )
    parser.add_argument(
        "--profile", action="store_true", help="profile one step of this tree (top operators, conv rates)"
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.profile:
        if args.threads:
            import torch

            torch.set_num_threads(args.threads)
        profile_step(args.setting, args.device, parse_sets(args.set))
        return
    if args.worker:
        import resource

        result = measure(args.setting, args.repeats, args.device, parse_sets(args.set))
        result["self_rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        print(json.dumps(result))
        return
    parse_sets(args.set + args.compare_set)  # fail early on a malformed item
    compare_env = parse_env(args.compare_env)
    versions = [("this tree", REPO / "src", args.set, None)]
    if args.compare_set:
        versions.append((" ".join(args.compare_set), REPO / "src", args.set + args.compare_set, None))
    if args.compare_env:
        versions.append((" ".join(args.compare_env), REPO / "src", args.set, compare_env))
    tmp = None
    if args.compare:
        tmp = tempfile.mkdtemp(prefix="depth360_bench_")
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "add", "--detach", tmp, args.compare],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        versions.append((args.compare, Path(tmp) / "src", [], None))
    try:
        results = [(name, run_child(src, args, sets, env)) for name, src, sets, env in versions]
    finally:
        if tmp:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", tmp], check=False)
    s = SETTINGS[args.setting]
    h, w = s["size"]
    print(
        f"training step, setting {args.setting}: {h}x{w} x {s['lenses']} lens(es), {s['real']} real "
        f"(+{s['sources']} source frames) + {s['sim']} sim, device {args.device}, "
        f"threads {results[0][1]['threads']}"
    )
    width = max(12, *(len(name) for name, _ in results))
    print(f"  {'version':<{width}} {'s/step':>8} {'peak RSS GiB':>13} {'peak tensors GiB':>17}")
    for name, r in results:
        rss, peak = r["self_rss"] / 2**30, r["peak_tensor"] / 2**30
        print(f"  {name:<{width}} {r['seconds']:8.2f} {rss:13.2f} {peak:17.2f}")
        if "camera_seconds" in r:
            share = 100 * r["camera_seconds"] / r["seconds"]
            print(
                f"  {'':<12} camera model (replay): {r['camera_seconds']:.2f} s = {share:.1f} % of the step"
            )
    (_, new), *others = results
    for ref, old in others:  # each other measurement against this tree's
        print(
            f"  this tree vs {ref}: speed-up {old['seconds'] / new['seconds']:.2f}x; peak RSS ratio "
            f"{new['self_rss'] / old['self_rss']:.2f}; "
            f"peak tensor ratio {new['peak_tensor'] / old['peak_tensor']:.2f}"
        )


if __name__ == "__main__":
    main()
