"""Figure: the axisymmetric model fitted to standard lenses (surfaces and ray-angle curves).

    python scripts/make_camera_figure.py [--out docs/figures/camera_model.png]

Left: projection surfaces z(w) (N_b = 32 segments, breakpoints marked). Middle: ray angle against
image radius for the true lens (line) and the fitted model (dots). Right: the fit's ray-angle
error. Also prints the max errors (the numbers in the README's table).
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import torch
from _figures import save

from depth360.cameras import Lens, axisymmetric_from_lens, max_ray_angle_error, to_opencv_fisheye

KITTI_K = [[0.58 * 640, 0, 0.5 * 640 - 0.5], [0, 1.92 * 192, 0.5 * 192 - 0.5], [0, 0, 1.0]]


def lenses() -> dict[str, tuple[Lens, tuple[int, int]]]:
    return {
        "equidistant 180°": (Lens.from_fov("equidistant", 180.0), (512, 512)),
        "equisolid 180°": (Lens.from_fov("equisolid", 180.0), (512, 512)),
        "stereographic 180°": (Lens.from_fov("stereographic", 180.0), (512, 512)),
        "orthographic 180°": (Lens.from_fov("orthographic", 180.0), (512, 512)),
        "pinhole (KITTI K)": (Lens.pinhole_from_K(torch.tensor(KITTI_K), 192, 640), (192, 640)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="docs/figures/camera_model.png")
    parser.add_argument("--segments", type=int, default=32)
    args = parser.parse_args()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    print(f"max ray-angle error of the N_b = {args.segments} fit:")
    for name, (lens, (h, w)) in lenses().items():
        cam = axisymmetric_from_lens(lens, args.segments, dtype=torch.float64)
        err = float(max_ray_angle_error(cam, lens, h, w))
        print(f"  {name:<20} {err:.4f} deg")
        ws = torch.linspace(0, 1, 400, dtype=torch.float64).unsqueeze(0)
        (line,) = axes[0].plot(ws[0], cam.surface(ws)[0], label=name)
        axes[0].plot(cam.b[0], cam.h[0], ".", color=line.get_color(), ms=3)
        # Ray angle against radius in the image (u units along the x axis through the principal point).
        rho_img = torch.linspace(0, 1, 400, dtype=torch.float64)
        u = lens.cx + rho_img
        uv = torch.stack([u, torch.full_like(u, lens.cy)], -1)
        rays_true, valid = lens.unproject(uv)
        th_true = torch.rad2deg(torch.acos(rays_true[:, 2].clamp(-1, 1)))
        rays_cam, _ = cam.unproject_uv(uv.unsqueeze(0))
        rays_cam = rays_cam[0] / rays_cam[0].norm(dim=-1, keepdim=True)
        th_cam = torch.rad2deg(torch.acos(rays_cam[:, 2].clamp(-1, 1)))
        keep = valid & (th_true <= 90)
        axes[1].plot(rho_img[keep], th_true[keep], color=line.get_color())
        axes[1].plot(rho_img[keep][::16], th_cam[keep][::16], "o", ms=3, color=line.get_color())
        axes[2].semilogy(
            rho_img[keep], (th_cam - th_true).abs()[keep].clamp_min(1e-6), color=line.get_color()
        )
    (exp,) = to_opencv_fisheye(
        axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0), args.segments), (128, 128)
    )
    print(
        f"OpenCV-fisheye export of the equidistant fit: max error {exp.max_error_deg:.4f} deg, "
        f"D = {exp.D.tolist()}"
    )
    axes[0].set(title=f"projection surface (N_b = {args.segments})", xlabel="w (XY radius)", ylabel="z")
    axes[0].legend(fontsize=8)
    axes[1].set(
        title="ray angle: lens (line) vs model (dots)",
        xlabel="image radius (normalised)",
        ylabel="angle from axis [deg]",
    )
    axes[2].axhline(0.1, color="k", ls="--", lw=0.8)
    axes[2].set(
        title="ray-angle error of the fit (dashed: 0.1°)",
        xlabel="image radius (normalised)",
        ylabel="error [deg]",
    )
    save(fig, args.out)


if __name__ == "__main__":
    main()
