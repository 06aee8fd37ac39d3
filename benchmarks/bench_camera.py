"""Benchmark: backproject + project, forward + backward, reference (min) vs fast (active) lookup.

Setting of issue 2: B = 12 samples x both lenses (24 cameras), 128 x 128 per lens, N_b = 32, the
camera parameters coming from a network (so gradients reach b, h, r, o). Prints time and peak
memory of each lookup and the ratios fast / reference (targets: <= 0.5 time, <= 0.25 memory).

    python benchmarks/bench_camera.py [--device cuda] [--repeats 5]
"""

from __future__ import annotations

import argparse

import torch

from depth360.cameras import AxisymmetricCamera
from depth360.geometry import CameraRig, transform_points
from depth360.utils.profiling import peak_memory_bytes, time_call


def make_step(lookup: str, batch: int, size: int, n_b: int, device: str):
    gen = torch.Generator().manual_seed(0)
    params = torch.rand(2 * batch, 2 * n_b + 4, generator=gen).to(device).requires_grad_(True)
    depth = (0.5 + 5 * torch.rand(2 * batch, 1, size, size, generator=gen)).to(device).requires_grad_(True)
    T = CameraRig().T_fb(device=device).expand(2 * batch, 4, 4)

    def step():
        cam = AxisymmetricCamera.from_network(params, lookup=lookup)
        points = cam.backproject(depth)
        grid, valid = cam.project(transform_points(T, points) + 0.05)
        loss = (grid * valid.permute(0, 2, 3, 1)).square().mean()
        loss.backward()
        params.grad = None
        depth.grad = None

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--batch", type=int, default=12)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--segments", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    print(
        f"backproject + project, fwd + bwd: B = {args.batch} x 2 lenses, {args.size}x{args.size}, "
        f"N_b = {args.segments}, device {args.device}, torch threads {torch.get_num_threads()}"
    )
    results = {}
    for lookup in ("min", "active"):
        step = make_step(lookup, args.batch, args.size, args.segments, args.device)
        seconds = time_call(step, repeats=args.repeats, device=args.device)
        peak = peak_memory_bytes(step, args.device)
        results[lookup] = (seconds, peak)
        print(f"  {lookup:>6}: {seconds * 1e3:8.1f} ms   peak {peak / 2**20:8.1f} MiB")
    (t_ref, m_ref), (t_fast, m_fast) = results["min"], results["active"]
    print(
        f"  ratio fast/reference: time {t_fast / t_ref:.3f}  (target <= 0.5)   "
        f"peak memory {m_fast / m_ref:.3f}  (target <= 0.25)"
    )


if __name__ == "__main__":
    main()
