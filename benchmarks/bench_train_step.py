"""Benchmark: one training step of the full objective at the paper's resolution and batch.

Paper setting (docs/design.md §1): 128 x 128 per lens, 12 real (A + one source B, both lenses) + 12 simulator
samples, N_b = 32, all terms of J, 4 scales. Prints seconds per step (median of a few), peak tensor
memory of a step, and the share of the step spent in the camera model, measured by replaying the
step's camera calls alone (rays of both lenses, then per scale the projections of the four
reconstructions, forward + backward into the camera parameters and depth).

    python benchmarks/bench_train_step.py [--size 128] [--real 12] [--sim 12] [--device cpu]
"""

from __future__ import annotations

import argparse

import torch

from depth360.cameras import AxisymmetricCamera
from depth360.module import Depth360Module
from depth360.utils.profiling import peak_memory_bytes, time_call


def synthetic_batch(b_real: int, b_sim: int, size: int, device: str) -> dict:
    g = torch.Generator().manual_seed(0)

    def rand(*shape):
        return torch.rand(*shape, generator=g).to(device)

    steps = torch.arange(-5, 6, dtype=torch.float32)
    foot = torch.stack([0.1 * steps, torch.zeros(11), torch.zeros(11)], -1)
    real = {
        "target": rand(b_real, 2, 3, size, size),
        "sources": rand(b_real, 1, 2, 3, size, size),
        "mask": torch.ones(b_real, 2, 1, size, size, dtype=torch.bool, device=device),
        "source_offsets": torch.randint(1, 6, (b_real, 1), generator=g).to(device),
        "T_ref": torch.eye(4, device=device).repeat(b_real, 1, 1, 1),
        "footprint_poses": foot.to(device).repeat(b_real, 1, 1),
        "footprint_valid": torch.ones(b_real, 11, dtype=torch.bool, device=device),
        "flipped": torch.zeros(b_real, dtype=torch.bool, device=device),
    }
    sim = {
        "image": rand(b_sim, 2, 3, size, size),
        "depth": 0.5 + 5 * rand(b_sim, 2, 1, size, size),
        "mask": torch.ones(b_sim, 2, 1, size, size, dtype=torch.bool, device=device),
        "flipped": torch.zeros(b_sim, dtype=torch.bool, device=device),
    }
    return {"real": real, "sim": sim}


def camera_replay(module: Depth360Module, b_real: int, size: int, device: str):
    """The camera-model work of one step, alone (forward + backward)."""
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--real", type=int, default=12)
    parser.add_argument("--sim", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    args = parser.parse_args()
    torch.manual_seed(0)
    module = Depth360Module(lens_size=(args.size, args.size)).to(args.device)
    module.log = lambda *a, **k: None  # no trainer attached
    module.log_dict = lambda *a, **k: None
    module.train()
    opt = module.configure_optimizers()
    batch = synthetic_batch(args.real, args.sim, args.size, args.device)

    def step():
        opt.zero_grad(set_to_none=True)
        module.training_step(batch, 0)["loss"].backward()
        opt.step()

    seconds = time_call(step, repeats=args.repeats, device=args.device)
    peak = peak_memory_bytes(step, args.device)
    cam_seconds = time_call(
        camera_replay(module, args.real, args.size, args.device), repeats=args.repeats, device=args.device
    )
    print(
        f"training step, {args.size}x{args.size} per lens, {args.real} real + {args.sim} sim, "
        f"device {args.device}, torch threads {torch.get_num_threads()}"
    )
    print(f"  seconds per step:      {seconds:8.2f}")
    print(f"  peak tensor memory:    {peak / 2**30:8.2f} GiB")
    print(f"  camera model (replay): {cam_seconds:8.2f} s = {100 * cam_seconds / seconds:.1f} % of the step")


if __name__ == "__main__":
    main()
