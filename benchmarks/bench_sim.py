"""Benchmark of depth360.sim (prints figures; not a test).

    PYTHONPATH=src python benchmarks/bench_sim.py            # fps, consistency, default preset time
    PYTHONPATH=src python benchmarks/bench_sim.py --no-preset

Figures:
* frames/s of the 256x128 dual-fisheye image + depth + floor mask (2x2 sub-samples, reflections on),
  in one process (1 and 2 torch threads) and with one process per core;
* multi-view consistency of the ``sim`` domain at 128 px (photometric error, depth error) and the lens
  seam error;
* wall time to generate the ``default`` preset (all domains, written to a temporary folder).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import torch

from depth360.sim import (
    FisheyeRenderer,
    compose,
    generate,
    generate_scene,
    noise_tile,
    plan_run,
    spec_from_config,
)
from depth360.sim.consistency import View, seam_error, warp_errors
from depth360.sim.generate import _rig_rays, tune_allocator

N_FRAMES = 40


def _setup(seed: int = 0):
    spec = spec_from_config(compose("default"))
    rays = _rig_rays(spec)
    renderer = FisheyeRenderer(rays, spec.domains["sim"].shading)
    scene = generate_scene(seed, spec.scene)
    run = plan_run(scene, N_FRAMES, spec.trajectory, seed)
    return spec, rays, renderer, scene, run


def render_fps(threads: int, seed: int = 0) -> tuple[float, float]:
    """Frames per second of one process with ``threads`` torch threads: per wall second and per
    CPU second of this process (the latter is what an idle machine gives; shared cores lower the former).
    """
    tune_allocator()
    torch.set_num_threads(threads)
    _, _, renderer, scene, run = _setup(seed)
    tile = noise_tile(11)
    for pose in run.poses[:3]:
        renderer.render(scene, tuple(pose), tile)
    t0, c0 = time.perf_counter(), time.process_time()
    for pose in run.poses:
        renderer.render(scene, tuple(pose), tile)
    n = len(run.poses)
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0) * threads


def parallel_fps(workers: int) -> tuple[float, float]:
    """Total frames per second of ``workers`` single-threaded processes rendering at once: the sum of
    their render-loop rates per wall second and per CPU second."""
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        list(pool.map(render_fps, [1] * workers, range(workers)))  # warm up imports
        rates = list(pool.map(render_fps, [1] * workers, range(workers)))
    return sum(r[0] for r in rates), sum(r[1] for r in rates)


def consistency() -> dict[str, float]:
    torch.set_num_threads(1)
    spec, rays, renderer, _, _ = _setup()
    lenses = {"f": spec.front, "b": spec.back}
    photo, depth, seam = [], [], []
    tile = noise_tile(11)
    outside = torch.cat([~(lr.valid & torch.isinf(lr.body)) for lr in (rays.front, rays.back)], 1).numpy()
    for seed in range(4):
        scene = generate_scene(seed, spec.scene)
        run = plan_run(scene, 30, spec.trajectory, seed)
        views = []
        for i in (10, 12, 15):
            f = renderer.render(scene, tuple(run.poses[i]), tile)
            views.append(
                View(f.image.numpy(), f.depth.numpy(), f.floor.numpy(), rays.mask.numpy(), run.poses[i])
            )
        seam.append(seam_error(views[0].image, outside, lenses, spec.rig)["seam"])
        for j in (1, 2):
            for lens in ("f", "b"):
                e = warp_errors(views[0], views[j], lenses, spec.rig, lens, lens)
                photo.append(e["photometric"])
                depth.append(e["depth_rel_median"])
    return {
        "photometric_mean": float(np.mean(photo)),
        "photometric_max": float(np.max(photo)),
        "depth_rel_median_max": float(np.max(depth)),
        "seam_mean": float(np.mean(seam)),
    }


def preset_time(preset: str = "default") -> tuple[float, float]:
    """Wall seconds and CPU seconds (this process and its workers) to generate ``preset``."""
    tmp = tempfile.mkdtemp(prefix="bench_sim_")
    try:
        cpu0 = _cpu_seconds()
        t0 = time.perf_counter()
        generate(compose(preset, {"progress": True}), os.path.join(tmp, "data"))
        return time.perf_counter() - t0, _cpu_seconds() - cpu0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _cpu_seconds() -> float:
    usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    return sum(u.ru_utime + u.ru_stime for u in usage)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-preset", action="store_true", help="skip generating the default preset")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    print(f"depth360.sim benchmark on {cores} cores, torch {torch.__version__}")
    print(f"render 256x128 (2 lenses x 128 px, 2x2 sub-samples) + depth + floor, {N_FRAMES} frames")
    print(f"  load average before: {os.getloadavg()[0]:.2f} (other processes share these cores)")
    for threads in sorted({1, min(2, cores)}):
        wall, cpu = render_fps(threads)
        print(f"  1 process, {threads} thread(s): {wall:6.1f} frames/s wall, {cpu:6.1f} per CPU-s x threads")
    wall, cpu = parallel_fps(cores)
    print(f"  {cores} processes x 1 thread: {wall:6.1f} frames/s wall in total, {cpu:6.1f} per CPU-s summed")
    print("  (per CPU-s: the rate each process would have with a core to itself)")
    c = consistency()
    print("consistency (sim domain, 128 px, frames 2 and 5 apart, same lens):")
    print(
        f"  photometric |I_A - warp(I_B)|: mean {c['photometric_mean']:.4f},"
        f" max {c['photometric_max']:.4f} (bar 0.02)"
    )
    print(f"  depth median relative error:  max {c['depth_rel_median_max']:.5f} (bar 0.01)")
    print(f"  lens seam colour difference:  mean {c['seam_mean']:.4f}")
    if not args.no_preset:
        load = os.getloadavg()[0]
        wall, cpu = preset_time()
        print(f"default preset generated in {wall:.1f} s wall (bar 180 s), load average before {load:.2f};")
        print(f"  {cpu:.1f} CPU-s in all, i.e. about {cpu / cores:.0f} s on {cores} otherwise idle cores")


if __name__ == "__main__":
    main()
