"""Camera models: round trips, gradients, the two lookups, known lenses, export, bad input."""

import math

import cv2
import numpy as np
import pytest
import torch

from depth360.cameras import (
    AxisymmetricCamera,
    HalfSphereCamera,
    Lens,
    PinholeCamera,
    axisymmetric_from_lens,
    lens_rays,
    max_ray_angle_error,
    pixel_grid,
    ray_angle_error,
    to_opencv_fisheye,
)
from depth360.cameras.export import OpenCVFisheye

N_B = 32
KITTI_K = torch.tensor([[0.58 * 640, 0, 0.5 * 640 - 0.5], [0, 1.92 * 192, 0.5 * 192 - 0.5], [0, 0, 1.0]])


def random_axisymmetric(batch=3, n=N_B, dtype=torch.float32, lookup="active", generator=None):
    params = torch.rand(batch, 2 * n + 4, dtype=dtype, generator=generator)
    # Keep r around 1 so that most of the image is in view.
    return AxisymmetricCamera.from_network(params, r_range=(0.8, 1.3), o_range=0.1, lookup=lookup)


def random_pinhole(batch=3, dtype=torch.float32):
    f = 0.8 + torch.rand(batch, 2, dtype=dtype) * 2.0
    c = (torch.rand(batch, 2, dtype=dtype) - 0.5) * 0.2
    K = torch.zeros(batch, 3, 3, dtype=dtype)
    K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = f[:, 0], f[:, 1], c[:, 0], c[:, 1], 1.0
    return PinholeCamera(K)


def models(dtype=torch.float32):
    return {
        "axisymmetric-active": random_axisymmetric(dtype=dtype),
        "axisymmetric-min": random_axisymmetric(dtype=dtype, lookup="min"),
        "half_sphere": HalfSphereCamera(3, dtype=dtype),
        "pinhole": random_pinhole(dtype=dtype),
    }


# ------------------------------------------------------------------------------------------ interface
@pytest.mark.parametrize("name", list(models()))
def test_round_trip_returns_pixel_grid(name):
    torch.manual_seed(1)
    cam = models()[name]
    h, w = 48, 40
    depth = 0.2 + 10 * torch.rand(cam.batch_size, 1, h, w)
    points = cam.backproject(depth)
    grid, valid = cam.project(points)
    in_view = cam.in_view(h, w)
    assert points.shape == (cam.batch_size, 3, h, w)
    assert grid.shape == (cam.batch_size, h, w, 2) and valid.shape == (cam.batch_size, 1, h, w)
    assert in_view.float().mean() > 0.5, "random cameras should see most of the image"
    assert bool((valid | ~in_view).all()), "every in-view pixel must project back into view"
    target = pixel_grid(h, w).expand_as(grid)
    err = (grid - target).abs().amax(-1)[in_view.squeeze(1)]
    assert float(err.max()) <= 1e-4
    # Z is the depth: backprojection must preserve it exactly.
    assert torch.allclose(points[:, 2:], depth)


def test_axisymmetric_matches_surface_definition():
    """Back-projected points lie on the ray through (x, y, z(x, y)) (eqs. camera_1, min_back)."""
    b = torch.tensor([[0.0, 0.5, 1.0]])
    h = torch.tensor([[1.0, 0.75, 0.0]])  # slopes -0.5 then -1.5: concave
    cam = AxisymmetricCamera(b, h, torch.tensor([[2.0, 1.0]]), torch.tensor([[0.1, -0.2]]))
    uv = torch.tensor([[[0.4, 0.2], [-0.6, 0.3]]])
    rays, valid = cam.unproject_uv(uv)
    xy = uv / torch.tensor([2.0, 1.0]) + torch.tensor([0.1, -0.2])
    w = xy.norm(dim=-1)
    z = torch.where(w < 0.5, 1.0 - 0.5 * w, 0.75 - 1.5 * (w - 0.5))
    assert torch.allclose(rays[..., :2], xy / z.unsqueeze(-1), atol=1e-6)
    assert bool(valid.all())


def test_axisymmetric_out_of_view():
    cam = random_axisymmetric(batch=1)
    pts = torch.tensor([[[0.1, 0.2, -1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 2.0]]])
    _, valid = cam.project_points(pts)
    assert not bool(valid[0, 0]) and not bool(valid[0, 1]), "behind / on the lens must be out of view"
    # Pixels outside the unit circle of the XY plane are out of view.
    far = torch.tensor([[[1.0, 1.0]]]) * 5.0
    _, v2 = AxisymmetricCamera(cam.b, cam.h, torch.ones(1, 2), torch.zeros(1, 2)).unproject_uv(far)
    assert not bool(v2.any())


def test_z_clamped_to_surface_range():
    cam = random_axisymmetric(batch=2, dtype=torch.float64)
    w = torch.linspace(0, 3, 50, dtype=torch.float64).expand(2, -1)
    z = cam.surface(w)
    assert bool((z <= cam.h[:, :1] + 1e-12).all()) and bool((z >= cam.h[:, -1:] - 1e-12).all())
    assert bool((z[:, w[0] > 1] == cam.h[:, -1:]).all())


def test_from_network_constraints():
    cam = random_axisymmetric(batch=16, n=8)
    b, h = cam.b, cam.h
    assert torch.allclose(b[:, 0], torch.zeros(16)) and torch.allclose(b[:, -1], torch.ones(16))
    assert bool((b[:, 1:] > b[:, :-1]).all())
    slopes = (h[:, 1:] - h[:, :-1]) / (b[:, 1:] - b[:, :-1])
    assert bool((slopes <= 0).all()) and bool((slopes[:, 1:] <= slopes[:, :-1] + 1e-6).all())
    assert torch.allclose(h[:, -1], torch.zeros(16))
    # The height scale is free: scaling slope increments scales h_0.
    p = torch.full((1, 2 * 8 + 4), 0.5)
    low = AxisymmetricCamera.from_network(p * torch.cat([torch.ones(8), 0.2 * torch.ones(8), torch.ones(4)]))
    high = AxisymmetricCamera.from_network(p)
    assert float(high.h[0, 0]) > 3 * float(low.h[0, 0])


def test_mid_range_network_output_is_a_plausible_fisheye():
    cam = AxisymmetricCamera.from_network(torch.full((1, 2 * N_B + 4), 0.5), r_range=(0.5, 1.5))
    err = max_ray_angle_error(cam, Lens.from_fov("equidistant", 180.0), 128, 128)
    assert float(err) < 12.0, "initial camera should be a rough 180-degree fisheye"


# ------------------------------------------------------------------------------------------ lookups
def test_active_and_min_lookups_agree_in_values_and_gradients():
    torch.manual_seed(3)
    params = torch.rand(4, 2 * N_B + 4)
    # 16 x 16: parameter gradients sum over pixels, and float32 summation noise grows with the count.
    h, w = 16, 16
    depth = 0.5 + 5 * torch.rand(4, 1, h, w)
    outs = {}
    for lookup in ("active", "min"):
        p = params.clone().requires_grad_(True)
        d = depth.clone().requires_grad_(True)
        cam = AxisymmetricCamera.from_network(p, r_range=(0.8, 1.3), o_range=0.1, lookup=lookup)
        pts = cam.backproject(d)
        valid = cam.in_view(h, w)
        # Move the points a little so that projection evaluates other surface positions.
        moved = pts + torch.tensor([0.05, -0.02, 0.1]).view(1, 3, 1, 1)
        grid, pvalid = cam.project(moved)
        mask = (valid & pvalid).squeeze(1)
        # A warp-like loss on the projections and a direction loss on the points (raw points run
        # to infinity at the rim, so their squares are no fair float32 comparison).
        direction = pts / pts.norm(dim=1, keepdim=True)
        loss = grid[mask].square().sum() + (direction * valid).sum()
        loss.backward()
        outs[lookup] = (direction.detach(), grid.detach(), mask, p.grad, d.grad, pts.detach())
    pa, ga, ma, gpa, gda, raw_a = outs["active"]
    pm, gm, mm, gpm, gdm, raw_m = outs["min"]
    assert torch.equal(ma, mm)
    view = valid.expand_as(pa)
    torch.testing.assert_close(pa[view], pm[view], rtol=1e-5, atol=1e-5)
    # Raw points too, away from the rim where X = Z x / z is ill-conditioned (z -> 0).
    tame = view & (pm[:, 2:3] > math.cos(math.radians(80.0)))
    torch.testing.assert_close(raw_a[tame], raw_m[tame], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(ga[ma], gm[mm], rtol=1e-5, atol=1e-5)
    # Gradients to 1e-5 relative to their scale.
    assert float((gpa - gpm).abs().max() / gpm.abs().max()) <= 1e-5
    assert float((gda - gdm).abs().max() / gdm.abs().max()) <= 1e-5


@pytest.mark.parametrize("lookup", ["active", "min"])
def test_gradcheck_backproject(lookup):
    torch.manual_seed(4)
    n, h, w = 4, 5, 4
    base = AxisymmetricCamera.from_network(torch.rand(2, 2 * n + 4, dtype=torch.float64), r_range=(0.9, 1.2))
    b, hh, r, o = (t.detach().clone().requires_grad_(True) for t in (base.b, base.h, base.r, base.o))
    depth = (1 + torch.rand(2, 1, h, w, dtype=torch.float64)).requires_grad_(True)
    in_view = base.in_view(h, w)

    def f(depth, b, hh, r, o):
        cam = AxisymmetricCamera(b, hh, r, o, lookup=lookup, validate=False)
        return cam.backproject(depth) * in_view

    assert torch.autograd.gradcheck(f, (depth, b, hh, r, o), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("lookup", ["active", "min"])
def test_gradcheck_project(lookup):
    torch.manual_seed(5)
    n = 4
    base = AxisymmetricCamera.from_network(torch.rand(2, 2 * n + 4, dtype=torch.float64), r_range=(0.9, 1.2))
    b, hh, r, o = (t.detach().clone().requires_grad_(True) for t in (base.b, base.h, base.r, base.o))
    pts = torch.randn(2, 3, 3, 4, dtype=torch.float64)
    pts[:, 2] = pts[:, 2].abs() + 0.5
    pts.requires_grad_(True)

    def f(pts, b, hh, r, o):
        cam = AxisymmetricCamera(b, hh, r, o, lookup=lookup, validate=False)
        return cam.project(pts)[0]

    assert torch.autograd.gradcheck(f, (pts, b, hh, r, o), eps=1e-6, atol=1e-5)


def test_gradcheck_pinhole_and_half_sphere():
    K = random_pinhole(2, torch.float64).K.requires_grad_(True)
    depth = (1 + torch.rand(2, 1, 3, 3, dtype=torch.float64)).requires_grad_(True)
    pts = torch.randn(2, 3, 2, 2, dtype=torch.float64)
    pts[:, 2] = pts[:, 2].abs() + 0.5
    pts.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda d, k: PinholeCamera(k).backproject(d), (depth, K))
    assert torch.autograd.gradcheck(lambda p, k: PinholeCamera(k).project(p)[0], (pts, K))
    hs = HalfSphereCamera(2, dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda d: hs.backproject(d) * hs.in_view(3, 3), (depth,))
    assert torch.autograd.gradcheck(lambda p: hs.project(p)[0], (pts,))


def test_gradient_reaches_only_active_segment():
    cam = random_axisymmetric(batch=1, n=8, dtype=torch.float64)
    b, h = cam.b.clone().requires_grad_(True), cam.h.clone().requires_grad_(True)
    w = ((b[0, 3] + b[0, 4]) / 2).detach().view(1, 1)  # inside segment 4 (between b_3 and b_4)
    AxisymmetricCamera(b, h, cam.r, cam.o, validate=False).surface(w).sum().backward()
    nonzero = (h.grad[0] != 0).nonzero().flatten().tolist()
    assert nonzero == [3, 4]


# ------------------------------------------------------------------------------------------ half sphere
def test_half_sphere_equations():
    cam = HalfSphereCamera(1, dtype=torch.float64)
    uv = torch.tensor([[[0.3, -0.4]]], dtype=torch.float64)
    rays, _ = cam.unproject_uv(uv)
    s = math.sqrt(1 - 0.09 - 0.16)
    assert torch.allclose(rays[0, 0], torch.tensor([0.3 / s, -0.4 / s, 1.0], dtype=torch.float64))
    p = torch.tensor([[[1.0, 2.0, 2.0]]], dtype=torch.float64)
    uv2, _ = cam.project_points(p)
    assert torch.allclose(uv2[0, 0], torch.tensor([1 / 3, 2 / 3], dtype=torch.float64))
    # It is exactly the orthographic 180-degree lens filling the square.
    err = max_ray_angle_error(cam, Lens.from_fov("orthographic", 180.0), 64, 64)
    assert float(err) < 1e-6


# ------------------------------------------------------------------------------------------ known lenses
@pytest.mark.parametrize("family", ["equidistant", "equisolid", "stereographic"])
def test_known_fisheye_fit_within_0p1_degree(family):
    lens = Lens.from_fov(family, 180.0)
    cam = axisymmetric_from_lens(lens, N_B, dtype=torch.float64)
    assert float(max_ray_angle_error(cam, lens, 512, 512)) <= 0.1
    # Equal-interval breakpoints (the paper's "known" convention).
    assert torch.allclose(cam.b[0], torch.linspace(0, 1, N_B + 1, dtype=torch.float64))


def test_known_fisheye_off_centre_and_float32():
    lens = Lens.from_fov("equisolid", 180.0, circle_radius=0.93, center=(0.04, -0.03), aspect=1.02)
    cam = axisymmetric_from_lens(lens, N_B)  # float32, the training dtype
    assert float(max_ray_angle_error(cam, lens, 256, 256)) <= 0.1


def test_known_pinhole_kitti_within_0p1_degree():
    lens = Lens.pinhole_from_K(KITTI_K, 192, 640)
    cam = axisymmetric_from_lens(lens, N_B, dtype=torch.float64)
    err, mask = ray_angle_error(cam, lens, 192, 640)
    assert bool(mask.all()), "the whole pinhole image must be in view"
    assert float(err.max()) <= 0.1
    # ... and projects like monodepth2's pinhole model.
    pin = PinholeCamera.from_relative(torch.tensor([[0.58, 0, 0.5], [0, 1.92, 0.5], [0, 0, 1]]))
    pts = torch.tensor([[[0.5, -0.2, 3.0], [-2.0, 0.4, 9.0]]])
    uv_a, _ = cam.to(torch.float32).project_points(pts)
    uv_p, _ = pin.project_points(pts)
    torch.testing.assert_close(uv_a, uv_p, atol=1e-5, rtol=0)


def test_wide_lens_beyond_180_is_masked_beyond_90_degrees():
    lens = Lens.from_fov("equidistant", 200.0)
    cam = axisymmetric_from_lens(lens, N_B, dtype=torch.float64)
    grid = pixel_grid(128, 128, dtype=torch.float64)
    rays, valid = lens.unproject(grid)
    theta = torch.rad2deg(torch.acos(rays[..., 2]))
    in_view = cam.in_view(128, 128)[0, 0]
    assert bool((in_view == (theta <= 90.0)).float().mean() > 0.99)
    ring = (theta > 90) & (theta <= 100)
    assert bool(ring.any()) and bool(valid[ring].all()), "the lens itself sees beyond 90 degrees"
    assert not bool(in_view[ring].any())


def test_kannala_brandt_lens_fit():
    K = torch.tensor([[40.0, 0, 63.5], [0, 40.0, 63.5], [0, 0, 1]])
    lens = Lens.opencv_fisheye(K, [0.02, -0.01, 0.003, -0.0005], 128, 128, fov_deg=180.0)
    cam = axisymmetric_from_lens(lens, N_B, dtype=torch.float64)
    assert float(max_ray_angle_error(cam, lens, 256, 256)) <= 0.1


def test_lens_matches_opencv_fisheye_projection():
    K = np.array([[40.0, 0, 63.5], [0, 41.0, 62.0], [0, 0, 1]])
    D = np.array([0.02, -0.01, 0.003, -0.0005])
    lens = Lens.opencv_fisheye(torch.from_numpy(K), torch.from_numpy(D), 128, 128, fov_deg=180.0)
    pts = np.random.default_rng(0).normal(size=(50, 3))
    pts[:, 2] = np.abs(pts[:, 2]) + 0.3
    px, _ = cv2.fisheye.projectPoints(pts[None], np.zeros(3), np.zeros(3), K, D)
    uv, _ = lens.project(torch.from_numpy(pts))
    ours = (uv.numpy() + 1) * 64 - 0.5
    np.testing.assert_allclose(ours, px[0], atol=1e-6)


# ------------------------------------------------------------------------------------------ export
def opencv_ray_errors(exp: OpenCVFisheye, rays: torch.Tensor, valid: torch.Tensor) -> np.ndarray:
    """Undistort every 128 x 128 pixel with OpenCV and the exported K, D; angle errors (deg) against
    the reference ``rays (H*W, 3)`` on ``valid`` pixels below the export's angle range."""
    grid = pixel_grid(128, 128, dtype=torch.float64).reshape(-1, 2)
    rays = rays / rays.norm(dim=-1, keepdim=True)
    theta_ref = torch.acos(rays[:, 2].clamp(-1, 1))
    keep = valid & (theta_ref < math.radians(exp.max_theta_deg))
    px = ((grid[keep] + 1) * 64 - 0.5).numpy().reshape(-1, 1, 2)
    und = cv2.fisheye.undistortPoints(px, exp.K.numpy(), exp.D.numpy())[:, 0]
    theta_cv = np.arctan(np.linalg.norm(und, axis=1))
    return np.degrees(np.abs(theta_cv - theta_ref[keep].numpy()))


def lens_reference(lens: Lens) -> tuple[torch.Tensor, torch.Tensor]:
    return lens.unproject(pixel_grid(128, 128, dtype=torch.float64).reshape(-1, 2))


def camera_reference(cam: AxisymmetricCamera) -> tuple[torch.Tensor, torch.Tensor]:
    rays, valid = cam.to(torch.float64).rays(128, 128)
    return rays[0].reshape(3, -1).T, valid.reshape(-1)


def test_opencv_export_of_equidistant_fit_agrees_with_lens():
    lens = Lens.from_fov("equidistant", 180.0, circle_radius=0.95, center=(0.03, -0.02))
    cam = axisymmetric_from_lens(lens, N_B)
    (exp,) = to_opencv_fisheye(cam, (128, 128))
    assert isinstance(exp, OpenCVFisheye) and exp.max_error_deg <= 0.1
    assert exp.max_theta_deg > 85.0
    assert opencv_ray_errors(exp, *lens_reference(lens)).max() <= 0.1


def test_export_reports_its_error_honestly():
    """A surface OpenCV's polynomial cannot follow (orthographic rim): the reported reprojection
    error is what cv2.fisheye.projectPoints really does with K, D relative to the exported surface."""
    cam = axisymmetric_from_lens(Lens.from_fov("orthographic", 180.0), N_B)
    (exp,) = to_opencv_fisheye(cam, (128, 128))
    rays, valid = camera_reference(cam)
    rays = rays / rays.norm(dim=-1, keepdim=True)
    keep = valid & (torch.acos(rays[:, 2].clamp(-1, 1)) < math.radians(exp.max_theta_deg))
    pts = rays[keep].numpy().reshape(1, -1, 3)
    px, _ = cv2.fisheye.projectPoints(pts, np.zeros(3), np.zeros(3), exp.K.numpy(), exp.D.numpy())
    target = ((pixel_grid(128, 128, dtype=torch.float64).reshape(-1, 2)[keep] + 1) * 64 - 0.5).numpy()
    measured = np.linalg.norm(px[0] - target, axis=1).max()
    assert exp.max_pixel_error > 0.1 and exp.max_error_deg > 0.5
    assert exp.max_pixel_error == pytest.approx(measured, rel=0.1)


def test_front_and_back_exported_separately():
    front = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0, center=(0.02, 0.0)), N_B)
    back = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0, center=(-0.03, 0.01)), N_B)
    both = AxisymmetricCamera(*(torch.cat([getattr(front, k), getattr(back, k)]) for k in "bhro"))
    f, b = to_opencv_fisheye(both, (128, 128))
    assert f.K[0, 2] > 64 > b.K[0, 2]


# ------------------------------------------------------------------------------------------ bad input
def test_bad_input_errors_name_the_argument():
    cam = random_axisymmetric(batch=2)
    with pytest.raises(ValueError, match=r"depth: expected shape \(2, 1, H, W\)"):
        cam.backproject(torch.ones(2, 3, 4, 4))
    with pytest.raises(ValueError, match="depth: expected finite"):
        cam.backproject(torch.full((2, 1, 4, 4), float("nan")))
    with pytest.raises(ValueError, match="depth: expected depth >= 0"):
        cam.backproject(-torch.ones(2, 1, 4, 4))
    with pytest.raises(ValueError, match=r"points: expected shape \(2, 3, H, W\)"):
        cam.project(torch.ones(2, 4, 4))
    with pytest.raises(ValueError, match="points: expected finite"):
        cam.project(torch.full((2, 3, 4, 4), float("inf")))
    b = torch.tensor([[0.0, 0.6, 0.5, 1.0]])
    h = torch.tensor([[1.0, 0.8, 0.5, 0.0]])
    with pytest.raises(ValueError, match="b: expected strictly increasing"):
        AxisymmetricCamera(b, h, torch.ones(1, 2), torch.zeros(1, 2))
    with pytest.raises(ValueError, match=r"h: expected shape \(1, 4\)"):
        AxisymmetricCamera(
            torch.tensor([[0.0, 0.5, 1.0, 1.0]]), h[:, :3], torch.ones(1, 2), torch.zeros(1, 2)
        )
    with pytest.raises(ValueError, match="concave"):
        AxisymmetricCamera(
            torch.tensor([[0.0, 0.5, 1.0]]),
            torch.tensor([[1.0, 0.1, 0.0]]),
            torch.ones(1, 2),
            torch.zeros(1, 2),
        )
    with pytest.raises(ValueError, match="r: expected r_x, r_y > 0"):
        AxisymmetricCamera(
            torch.tensor([[0.0, 0.5, 1.0]]),
            torch.tensor([[1.0, 0.8, 0.0]]),
            -torch.ones(1, 2),
            torch.zeros(1, 2),
        )
    with pytest.raises(ValueError, match="b: expected b_0 = 0 and b_N = 1"):
        AxisymmetricCamera(
            torch.tensor([[0.0, 0.5, 0.9]]),
            torch.tensor([[1.0, 0.8, 0.0]]),
            torch.ones(1, 2),
            torch.zeros(1, 2),
        )
    with pytest.raises(ValueError, match="params: expected"):
        AxisymmetricCamera.from_network(torch.rand(2, 7))
    with pytest.raises(ValueError, match="K: expected shape"):
        PinholeCamera(torch.eye(3))
    with pytest.raises(ValueError, match="family: expected one of"):
        Lens("fancy", 1.0, 1.0)
    with pytest.raises(ValueError, match="fov_deg"):
        Lens.from_fov("pinhole", 190.0)
    with pytest.raises(ValueError, match="fx, fy: expected positive"):
        Lens("equidistant", -1.0, 1.0)


# ---------------------------------------------------------------------------------- parametric models
PARAMETRIC = {
    "ucm": [0.6, 0.62, 0.02, -0.01, 0.6],
    "eucm": [0.6, 0.62, 0.02, -0.01, 0.6, 1.2],
    "ds": [0.5, 0.52, 0.02, -0.01, -0.2, 0.58],
}


@pytest.mark.parametrize("model", sorted(PARAMETRIC))
def test_parametric_round_trip_and_gradients(model):
    from depth360.cameras import ParametricCamera

    torch.manual_seed(0)
    cam = ParametricCamera(torch.tensor([PARAMETRIC[model]], dtype=torch.float64), model)
    uv = torch.rand(1, 500, 2, dtype=torch.float64) * 2 - 1
    rays, valid = cam.unproject_uv(uv)
    assert 0.5 < float(valid.double().mean()) < 1.0  # a fisheye: the image corners are beyond 90 deg
    back, valid_back = cam.project_points(rays * 2.5)
    assert bool(valid_back[valid].all())
    torch.testing.assert_close(back[valid], uv[valid], atol=1e-9, rtol=0)
    # Out-of-view rays stay finite (and point at the rim).
    assert bool(torch.isfinite(rays).all())
    p = cam.params.clone().requires_grad_(True)
    pts = (rays[valid] * 2.5).unsqueeze(0)[:, :20]
    assert torch.autograd.gradcheck(
        lambda q: ParametricCamera(q, model).project_points(pts)[0], (p,), eps=1e-6, atol=1e-5
    )


def test_parametric_special_cases():
    """UCM at alpha = 0 is the pinhole camera; EUCM at beta = 1 and DS at xi = 0 are UCM."""
    from depth360.cameras import ParametricCamera, PinholeCamera

    torch.manual_seed(0)
    pts = torch.randn(1, 200, 3, dtype=torch.float64) + torch.tensor([0.0, 0.0, 3.0], dtype=torch.float64)
    ucm0 = ParametricCamera(torch.tensor([[1.1, 1.2, 0.05, -0.02, 0.0]], dtype=torch.float64), "ucm")
    pin = PinholeCamera.from_normalised(1.1, 1.2, 0.05, -0.02).to(torch.float64)
    (a, va), (b, vb) = ucm0.project_points(pts), pin.project_points(pts)
    assert torch.equal(va, vb) and int(va.sum()) > 50
    torch.testing.assert_close(a[va], b[vb])
    ucm = ParametricCamera(torch.tensor([[0.6, 0.6, 0.0, 0.0, 0.55]], dtype=torch.float64), "ucm")
    eucm = ParametricCamera(torch.tensor([[0.6, 0.6, 0.0, 0.0, 0.55, 1.0]], dtype=torch.float64), "eucm")
    ds = ParametricCamera(torch.tensor([[0.6, 0.6, 0.0, 0.0, 0.0, 0.55]], dtype=torch.float64), "ds")
    for other in (eucm, ds):
        torch.testing.assert_close(other.project_points(pts), ucm.project_points(pts))
    with pytest.raises(ValueError, match="params"):
        ParametricCamera(torch.zeros(1, 5), "ds")
    with pytest.raises(ValueError, match="model"):
        ParametricCamera(torch.zeros(1, 5), "kb")


@pytest.mark.parametrize(("model", "bound"), [("ucm", 0.5), ("eucm", 0.1), ("ds", 0.15)])
def test_parametric_models_fit_the_simulators_fisheye(model, bound):
    """Learnable intrinsics fitted to the simulator's off-centre equidistant 190-degree lens by ray
    alignment reach the model's accuracy (the lens-recovery table's floor for each baseline)."""
    from depth360.cameras.providers import GlobalParametricCamera
    from depth360.config import CameraConfig

    lens = Lens.from_dict(
        {"family": "equidistant", "fx": 0.5911, "fy": 0.5911, "cx": 0.02, "cy": -0.015, "fov_deg": 190.0}
    )
    prov = GlobalParametricCamera(CameraConfig(model=f"learned_{model}"), 1, model)
    true, ok = lens_rays(lens, 48, 48, dtype=torch.float32)
    seen = ok & (true[..., 2] >= 0)
    opt = torch.optim.Adam(prov.parameters(), lr=2e-2)
    for _ in range(400):
        rays = prov(None, 1)[0].rays(48, 48)[0][0].permute(1, 2, 0)
        loss = (1 - (rays / rays.norm(dim=-1, keepdim=True) * true).sum(-1))[seen].mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    err, mask = ray_angle_error(prov(None, 1)[0], lens, 96, 96)
    assert float(err[mask].median()) < bound
    fx, fy, cx, cy = prov.intrinsics()[0, :4].tolist()
    assert cx == pytest.approx(0.02, abs=2e-3) and cy == pytest.approx(-0.015, abs=2e-3)


def _kalibr_project(model: str, intrinsics: list[float], p: np.ndarray) -> np.ndarray:
    """Kalibr's / basalt's published projections (pixels), written independently of depth360's."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    if model == "ds":
        xi, alpha, fu, fv, pu, pv = intrinsics
        d1 = np.sqrt(x * x + y * y + z * z)
        d2 = np.sqrt(x * x + y * y + (xi * d1 + z) ** 2)
        den = alpha * d2 + (1 - alpha) * (xi * d1 + z)
    elif model == "eucm":
        alpha, beta, fu, fv, pu, pv = intrinsics
        den = alpha * np.sqrt(beta * (x * x + y * y) + z * z) + (1 - alpha) * z
    else:  # omni (Mei)
        xi, fu, fv, pu, pv = intrinsics
        den = z + xi * np.sqrt(x * x + y * y + z * z)
    return np.stack([fu * x / den + pu, fv * y / den + pv], axis=1)


@pytest.mark.parametrize(
    ("model", "fit_model", "bound_px"), [("ds", "ds", 0.6), ("eucm", "eucm", 0.2), ("omni", "ucm", 0.6)]
)
def test_kalibr_export_projects_the_lens_rays_onto_their_pixels(model, fit_model, bound_px):
    """A parametric fit of the simulator's off-centre equidistant lens, exported as a Kalibr camera at
    128 px: Kalibr's own projection formula (parameter order, Mei's xi for UCM, pixel centres at
    integers) takes each pixel's true ray back to that pixel."""
    from depth360.cameras.export import fit_parametric, kalibr_camera

    lens = Lens.from_dict(
        {"family": "equidistant", "fx": 0.5911, "fy": 0.5911, "cx": 0.02, "cy": -0.015, "fov_deg": 190.0}
    )
    fit = fit_parametric(axisymmetric_from_lens(lens, 32), fit_model)
    assert fit.median_error_deg < 0.2 and fit.max_error_deg < 0.5
    cam = kalibr_camera(fit, (128, 128), model, "/front")
    assert cam["camera_model"] == model and cam["resolution"] == [128, 128]
    assert cam["max_ray_angle_error_deg"] == fit.max_error_deg
    rays, ok = lens_rays(lens, 128, 128)
    seen = (ok & (rays[..., 2] > 0.05)).reshape(-1).numpy()
    px = ((pixel_grid(128, 128, dtype=torch.float64) + 1) * 64 - 0.5).reshape(-1, 2).numpy()[seen]
    proj = _kalibr_project(model, cam["intrinsics"], rays.reshape(-1, 3).numpy()[seen])
    err = np.linalg.norm(proj - px, axis=1)
    assert np.median(err) < bound_px / 3 and err.max() < bound_px, (np.median(err), err.max())
    # A wrong parameter order is caught: swapping the first two intrinsics moves pixels far.
    swapped = [cam["intrinsics"][1], cam["intrinsics"][0], *cam["intrinsics"][2:]]
    assert (
        np.median(
            np.linalg.norm(_kalibr_project(model, swapped, rays.reshape(-1, 3).numpy()[seen]) - px, axis=1)
        )
        > 1.0
    )
    with pytest.raises(ValueError, match="expected a"):
        kalibr_camera(fit, (128, 128), "eucm" if model != "eucm" else "ds", "/front")
