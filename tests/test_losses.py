"""Each term of J on constructed cases where the answer is known."""

import kornia
import pytest
import torch

from depth360.cameras import Lens, axisymmetric_from_lens
from depth360.geometry import CameraRig, footprint_disc, footprint_points, sparse_depth, transform_points
from depth360.losses import (
    INVALID_ERROR,
    alhashim_depth_loss,
    blended_image_loss,
    footprint_consistency_loss,
    gaussian_blur3,
    identity_errors,
    lower_boundary_loss,
    min_reprojection_loss,
    photometric_error,
    photometric_errors,
    pose_loss,
    smoothness_loss,
)


def floor_depth(camera, h_cam, size):
    """Z-depth of an infinite floor plane h_cam below the lens, for every pixel (0 above horizon)."""
    rays, valid = camera.rays(size, size)
    y = rays[:, 1:2]
    depth = torch.where(y > 1e-3, h_cam / y.clamp_min(1e-3), torch.zeros_like(y))
    return depth, valid & (y > 1e-3)


# ------------------------------------------------------------------------------------------ photometric
def test_photometric_error_zero_for_identical_and_grows_with_difference():
    img = torch.rand(2, 3, 16, 16)
    assert float(photometric_error(img, img).abs().max()) < 1e-5
    e1 = photometric_error((img + 0.05).clamp(0, 1), img).mean()
    e2 = photometric_error((img + 0.2).clamp(0, 1), img).mean()
    assert 0 < e1 < e2


def test_photometric_weights():
    a, b = torch.rand(1, 3, 8, 8), torch.rand(1, 3, 8, 8)
    l1_only = photometric_error(a, b, ssim_weight=0.0, l1_weight=1.0)
    assert torch.allclose(l1_only, (a - b).abs().mean(1, keepdim=True))


def test_min_reprojection_picks_valid_minimum_and_masks():
    errors = torch.tensor([[[[0.5, 0.2]], [[0.1, 0.9]]]])  # (B=1, S=2, H=1, W=2)
    valid = torch.tensor([[[[True, True]], [[False, True]]]])
    mask = torch.ones(1, 1, 1, 2, dtype=torch.bool)
    loss, best, choice = min_reprojection_loss(errors, valid, mask)
    # Pixel 0: source 1 is invalid although smaller -> 0.5; pixel 1: min(0.2, 0.9).
    assert torch.allclose(best.flatten(), torch.tensor([0.5, 0.2]))
    assert choice.flatten().tolist() == [0, 0]
    assert float(loss) == pytest.approx(0.35)
    # A pixel with no valid source is excluded, not scored with INVALID_ERROR.
    none_valid = torch.zeros_like(valid)
    none_valid[..., 1] = True
    loss2, best2, _ = min_reprojection_loss(errors, none_valid, mask)
    assert float(best2[0, 0, 0, 0]) == INVALID_ERROR and float(loss2) == pytest.approx(0.2)


# ------------------------------------------------------------------------------------------ J_depth
def test_alhashim_loss_zero_on_gt_and_positive_otherwise():
    gt = 1 + 5 * torch.rand(2, 1, 16, 16)
    valid = torch.ones_like(gt, dtype=torch.bool)
    assert float(alhashim_depth_loss(gt, gt, valid, min_depth=0.1, max_depth=20)) < 1e-4
    worse = alhashim_depth_loss(gt * 1.3, gt, valid, min_depth=0.1, max_depth=20)
    assert float(worse) > 0.01


def test_alhashim_loss_ignores_invalid_pixels():
    gt = 1 + 5 * torch.rand(1, 1, 16, 16)
    valid = torch.ones_like(gt, dtype=torch.bool)
    valid[..., :8] = False
    pred = gt.clone()
    pred[..., :8] = 100.0  # wrong only where there is no GT
    assert float(alhashim_depth_loss(pred, gt, valid, min_depth=0.1, max_depth=20)) < 1e-4


def test_alhashim_loss_is_on_inverse_depth():
    """An error at 1 m costs more than the same relative error at 10 m (y = max / depth)."""
    near, far = torch.full((1, 1, 8, 8), 1.0), torch.full((1, 1, 8, 8), 10.0)
    valid = torch.ones_like(near, dtype=torch.bool)
    l_near = alhashim_depth_loss(near * 1.1, near, valid, min_depth=0.1, max_depth=20)
    l_far = alhashim_depth_loss(far * 1.1, far, valid, min_depth=0.1, max_depth=20)
    assert float(l_near) > 1.5 * float(l_far)


# ------------------------------------------------------------------------------------------ floor
def test_lower_boundary_zero_above_floor_positive_below():
    points = torch.zeros(1, 3, 4, 4)
    points[:, 1] = 0.3  # 0.3 m below the camera, floor at 0.57 m
    valid = torch.ones(1, 1, 4, 4, dtype=torch.bool)
    assert float(lower_boundary_loss(points, valid, 0.57)) == 0.0
    points[0, 1, 0, 0] = 1.57  # one point 1 m below the floor
    assert float(lower_boundary_loss(points, valid, 0.57)) == pytest.approx(1.0 / 16)
    valid[0, 0, 0, 0] = False  # masked points do not count
    assert float(lower_boundary_loss(points, valid, 0.57)) == 0.0


def test_lower_boundary_gradient_pushes_points_up():
    points = torch.zeros(1, 3, 1, 1)
    points[:, 1] = 1.0
    points.requires_grad_(True)
    lower_boundary_loss(points, torch.ones(1, 1, 1, 1, dtype=torch.bool), 0.57).backward()
    assert float(points.grad[0, 1]) > 0  # descending moves Y (down) towards the floor


def test_footprint_consistency_zero_on_gt_floor_depth():
    rig = CameraRig()
    cam = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0), 32)
    # Nearest point wins in each pixel, so D_bar sits up to half a pixel nearer than the pixel centre:
    # a fine image keeps that quantisation small.
    size = 256
    poses = torch.stack([torch.tensor([0.12 * k, 0.0, 0.0]) for k in range(-5, 6)]).unsqueeze(0)
    pts = transform_points(rig.T_rf().unsqueeze(0), footprint_points(poses, footprint_disc()))
    gt, gt_mask = sparse_depth(cam, pts, size, size)
    floor, floor_valid = floor_depth(cam, rig.h_cam, size)
    assert float(footprint_consistency_loss(gt, gt, gt_mask)) == 0.0
    # The true floor depth agrees with the footprint GT up to where in its pixel each point fell.
    m = gt_mask & floor_valid & (gt > 0.4)
    rel = ((floor - gt).abs() / gt)[m]
    assert float(rel.median()) < 0.02 and float(rel.max()) < 0.15
    # A "hole" in the floor (the reflection artefact: depth too large) is penalised.
    assert float(footprint_consistency_loss(floor * 1.5, gt, m)) > 10 * float(
        footprint_consistency_loss(floor, gt, m)
    )


def test_floor_depth_is_above_lower_boundary():
    cam = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0), 32)
    floor, valid = floor_depth(cam, 0.57, 64)
    points = cam.backproject(floor)
    assert float(lower_boundary_loss(points, valid, 0.57)) < 1e-6
    assert float(lower_boundary_loss(cam.backproject(floor * 1.3), valid, 0.57)) > 0.05


# ------------------------------------------------------------------------------------------ pose / smooth
def test_pose_loss():
    T = torch.eye(4).repeat(3, 1, 1)
    T[:, :3, 3] = torch.randn(3, 3)
    assert float(pose_loss(T, T)) == 0.0
    T2 = T.clone()
    T2[:, 0, 3] += 0.1
    assert float(pose_loss(T2, T)) == pytest.approx(0.01, rel=1e-4)
    valid = torch.tensor([True, False, False])
    T2[1:, 1, 3] += 5.0  # errors only where no reference exists
    assert float(pose_loss(T2, T, valid)) == pytest.approx(0.01, rel=1e-4)


def test_smoothness():
    img = torch.rand(1, 3, 16, 16)
    flat = torch.full((1, 1, 16, 16), 0.3)
    assert float(smoothness_loss(flat, img)) == 0.0
    noisy = flat + 0.1 * torch.rand_like(flat)
    assert float(smoothness_loss(noisy, img)) > 0
    # Disparity edges on image edges cost less than on flat image areas.
    edge_img = torch.zeros(1, 3, 16, 16)
    edge_img[..., 8:] = 1.0
    step = torch.full((1, 1, 16, 16), 0.2)
    step[..., 8:] = 0.6
    assert float(smoothness_loss(step, edge_img)) < 0.5 * float(
        smoothness_loss(step, torch.zeros_like(edge_img))
    )
    # Masked pixels (outside the image circle) do not contribute.
    mask = torch.ones(1, 1, 16, 16, dtype=torch.bool)
    mask[..., 6:10] = False
    assert float(smoothness_loss(step, torch.zeros_like(edge_img), mask)) == 0.0


def test_bad_shapes():
    with pytest.raises(ValueError, match="target: expected shape"):
        photometric_error(torch.rand(1, 3, 4, 4), torch.rand(1, 3, 4, 5))
    with pytest.raises(ValueError, match="valid: expected shape"):
        alhashim_depth_loss(
            torch.rand(1, 1, 4, 4), torch.rand(1, 1, 4, 4), torch.ones(1, 1, 4), min_depth=0.1, max_depth=1
        )
    with pytest.raises(ValueError, match="points: expected shape"):
        lower_boundary_loss(torch.rand(1, 2, 4, 4), torch.ones(1, 1, 4, 4, dtype=torch.bool), 0.5)


def test_image_loss_is_the_blended_loss_of_each_lens_reconstruction():
    """J_bimg at one scale = per target lens, the blended loss of its reconstructions (eq. jbimg):
    with the identity transform and the same lens, a depth-independent warp reproduces the source."""
    from depth360.cameras import HalfSphereCamera
    from depth360.losses import blended_image_loss, image_loss, reconstructions

    g = torch.Generator().manual_seed(0)
    b, n, h, w = 2, 2, 32, 32
    cams = [HalfSphereCamera(b) for _ in range(n)]
    rays = [c.rays(h, w) for c in cams]
    points = [r * (1 + torch.rand(b, 1, h, w, generator=g)) for r, _ in rays]
    target = torch.rand(b, n, 3, h, w, generator=g)
    sources = torch.rand(b, 1, n, 3, h, w, generator=g)
    mask = torch.ones(b, n, 1, h, w, dtype=torch.bool)
    scored = [v & mask[:, a] for a, (_, v) in enumerate(rays)]
    eye = torch.eye(4)
    warps = {"lens_transforms": [eye, eye], "source_lenses": [[0, 1], [0, 1]]}
    T = eye.expand(b, 1, 4, 4)
    got = image_loss(points, cams, T, sources, target, mask, scored, **warps)
    recon, valid = reconstructions(points, cams, T, sources, mask, **warps)
    assert torch.equal(got.recon, recon) and torch.equal(got.valid, valid)
    assert got.recon.shape == (b, n, 2, 3, h, w)
    for a in range(n):
        want, choice = blended_image_loss(recon[:, a], valid[:, a], target[:, a], scored[a])
        assert torch.equal(got.per_lens[a], want) and torch.equal(got.choices[a], choice)
    # No motion: the same-lens reconstruction is the source image itself (inside the image circle).
    inside = valid[:, 0, 0, 0] & rays[0][1][:, 0]
    assert torch.allclose(
        recon[:, 0, 0].permute(0, 2, 3, 1)[inside], sources[:, 0, 0].permute(0, 2, 3, 1)[inside], atol=1e-4
    )
    # Auto-masking: with sources equal to the target, the identity entries win and the loss vanishes.
    same = target.unsqueeze(1)
    masked = image_loss(points, cams, T, same, target, mask, scored, automask=True, **warps)
    assert all(float(v) < 1e-4 for v in masked.per_lens)
    assert all(int(c.max()) == 2 for c in masked.choices)  # index 2 = the identity entry


def test_photometric_errors_equal_the_per_candidate_error_values_and_gradients():
    """The one-pass form (target statistics filtered once) is the straightforward loop, in float64."""
    g = torch.Generator().manual_seed(3)
    cand = torch.rand(2, 5, 3, 12, 15, generator=g, dtype=torch.float64, requires_grad=True)
    target = torch.rand(2, 3, 12, 15, generator=g, dtype=torch.float64, requires_grad=True)
    for weights in ({}, {"ssim_weight": 0.0, "l1_weight": 1.0}, {"ssim_weight": 0.3, "l1_weight": 0.7}):
        loop = torch.cat([photometric_error(cand[:, k], target, **weights) for k in range(5)], 1)
        fused = photometric_errors(cand, target, **weights)
        assert fused.shape == (2, 5, 12, 15)
        torch.testing.assert_close(fused, loop, rtol=0, atol=1e-12)
        w = torch.rand(loop.shape, generator=g, dtype=torch.float64)
        g_loop = torch.autograd.grad((w * loop).sum(), (cand, target))
        g_fused = torch.autograd.grad((w * fused).sum(), (cand, target))
        for a, b in zip(g_fused, g_loop):
            torch.testing.assert_close(a, b, rtol=0, atol=1e-12)


def test_gaussian_blur3_is_kornias_ssim_window_in_values_and_gradients():
    g = torch.Generator().manual_seed(5)
    x = torch.rand(2, 4, 7, 9, generator=g, dtype=torch.float64, requires_grad=True)
    kernel = kornia.filters.get_gaussian_kernel1d(3, 1.5, dtype=torch.float64)
    ours, ref = gaussian_blur3(x), kornia.filters.filter2d_separable(x, kernel, kernel)
    torch.testing.assert_close(ours, ref, rtol=0, atol=1e-14)
    w = torch.rand(ref.shape, generator=g, dtype=torch.float64)
    (g_ours,), (g_ref,) = (torch.autograd.grad((w * y).sum(), x) for y in (ours, ref))
    torch.testing.assert_close(g_ours, g_ref, rtol=0, atol=1e-14)


def test_alhashim_ssim_term_is_kornias_ssim_map():
    """J_depth's SSIM part (one-pass form) against kornia.metrics.ssim on the same inverse depth."""
    g = torch.Generator().manual_seed(6)
    gt = 0.5 + 5 * torch.rand(2, 1, 11, 13, generator=g, dtype=torch.float64)
    pred = (gt * (0.7 + 0.6 * torch.rand(gt.shape, generator=g, dtype=torch.float64))).requires_grad_()
    valid = torch.rand(gt.shape, generator=g) > 0.3
    ours = alhashim_depth_loss(pred, gt, valid, min_depth=0.1, max_depth=20.0, l1_weight=0.0, grad_weight=0.0)
    y_hat, y = 0.1 / pred.clamp(0.1, 20.0), 0.1 / gt
    y = torch.where(valid, y, y_hat.detach())
    ref_map = ((1 - kornia.metrics.ssim(y_hat, y, 3, max_val=1.0, padding="same")) / 2).clamp(0, 1)
    ref = ref_map[valid].mean()
    torch.testing.assert_close(ours, ref, rtol=0, atol=1e-13)
    (g_ours,), (g_ref,) = (torch.autograd.grad(v, pred) for v in (ours, ref))
    torch.testing.assert_close(g_ours, g_ref, rtol=0, atol=1e-13)


def test_blended_image_loss_precomputed_identity_equals_identity_sources():
    g = torch.Generator().manual_seed(4)
    recon = torch.rand(2, 4, 3, 10, 10, generator=g)
    valid = torch.rand(2, 4, 1, 10, 10, generator=g) > 0.2
    target, sources = torch.rand(2, 3, 10, 10, generator=g), torch.rand(2, 2, 3, 10, 10, generator=g)
    scored = torch.ones(2, 1, 10, 10, dtype=torch.bool)
    torch.manual_seed(0)
    direct = blended_image_loss(recon, valid, target, scored, identity_sources=sources)
    torch.manual_seed(0)
    ident = identity_errors(sources, target)
    pre = blended_image_loss(recon, valid, target, scored, identity=ident)
    torch.testing.assert_close(pre[0], direct[0])
    assert torch.equal(pre[1], direct[1])
    # The identity entries win where a source equals the target (a static pixel is masked out).
    _, choice = blended_image_loss(
        recon, valid, target, scored, identity=identity_errors(target[:, None], target)
    )
    assert bool((choice == 4).all())
    with pytest.raises(ValueError, match="not both"):
        blended_image_loss(recon, valid, target, scored, identity_sources=sources, identity=ident)
