"""Geometry: transforms, the rig, exact unicycle integration, footprint and sparse depth."""

import math

import pytest
import torch

from depth360.cameras import AxisymmetricCamera, Lens, axisymmetric_from_lens
from depth360.geometry import (
    CameraRig,
    floor_z,
    footprint_disc,
    footprint_points,
    integrate_trajectory,
    invert_transform,
    pose_from_axis_angle,
    relative_pose,
    se2_to_matrix,
    sparse_depth,
    transform_points,
)


def euler_reference(v, omega, dt, substeps=10_000):
    """Sub-stepped Euler integration of the unicycle (heading sampled mid-substep), float64."""
    x = y = yaw = 0.0
    for vi, wi, dti in zip(v, omega, dt):
        h = dti / substeps
        for _ in range(substeps):
            mid = yaw + 0.5 * wi * h
            x += vi * math.cos(mid) * h
            y += vi * math.sin(mid) * h
            yaw += wi * h
    return x, y, yaw


def test_unicycle_matches_fine_euler():
    v = [0.4, 0.55, -0.2, 0.3, 0.0, 0.5]
    omega = [0.8, -1.2, 0.3, 1e-9, 0.7, 0.0]
    dt = [0.2, 0.25, 0.2, 0.2, 0.3, 0.2]
    traj = integrate_trajectory(
        torch.tensor([v], dtype=torch.float64),
        torch.tensor([omega], dtype=torch.float64),
        torch.tensor([dt], dtype=torch.float64),
    )
    x, y, yaw = euler_reference(v, omega, dt)
    end = traj[0, -1]
    assert abs(float(end[0]) - x) <= 1e-6 and abs(float(end[1]) - y) <= 1e-6
    assert abs(float(end[2]) - yaw) <= 1e-6
    assert traj.shape == (1, 7, 3) and torch.equal(traj[0, 0], torch.zeros(3, dtype=torch.float64))


@pytest.mark.parametrize("omega", [0.0, 1e-12, 1e-7, -1e-5])
def test_unicycle_small_omega_is_exact(omega):
    v, dt = 0.5, 0.2
    for dtype, tol in ((torch.float64, 1e-15), (torch.float32, 1e-7)):
        traj = integrate_trajectory(
            torch.tensor([[v]], dtype=dtype),
            torch.tensor([[omega]], dtype=dtype),
            torch.tensor(dt, dtype=dtype),
        )
        a = omega * dt
        exact_x = v * dt * (math.sin(a) / a if a else 1.0)
        # (1 - cos a) / a written as 2 sin^2(a / 2) / a: the cos form cancels catastrophically.
        exact_y = v * dt * (2 * math.sin(a / 2) ** 2 / a if a else 0.0)
        assert torch.isfinite(traj).all()
        assert abs(float(traj[0, 1, 0]) - exact_x) <= tol * 10
        assert abs(float(traj[0, 1, 1]) - exact_y) <= max(tol * abs(exact_y) * 10, 1e-30)


def test_relative_pose_backwards_is_inverse():
    v = torch.tensor([[0.3, 0.4, 0.5]], dtype=torch.float64)
    w = torch.tensor([[0.2, -0.5, 0.9]], dtype=torch.float64)
    fwd = relative_pose(v, w, 0.2, True)
    back = relative_pose(v, w, 0.2, False)
    T = se2_to_matrix(fwd) @ se2_to_matrix(back)
    assert torch.allclose(T, torch.eye(4, dtype=torch.float64).unsqueeze(0), atol=1e-12)


def test_transforms_round_trip_and_monodepth2_pose():
    aa = torch.tensor([[0.1, -0.3, 0.2]])
    t = torch.tensor([[0.5, 0.1, -0.2]])
    T = pose_from_axis_angle(aa, t)
    pts = torch.randn(1, 3, 4, 5)
    back = transform_points(invert_transform(T), transform_points(T, pts))
    assert torch.allclose(back, pts, atol=1e-5)
    Tinv = pose_from_axis_angle(aa, t, invert=True)
    assert torch.allclose(Tinv @ T, torch.eye(4).unsqueeze(0), atol=1e-6)
    R = T[0, :3, :3]
    assert torch.allclose(R @ R.T, torch.eye(3), atol=1e-6) and float(torch.det(R)) == pytest.approx(
        1.0, abs=1e-6
    )


def test_rig_frames():
    rig = CameraRig(h_cam=0.57, l_cam=0.12)
    T_rf, T_fb = rig.T_rf(dtype=torch.float64), rig.T_fb(dtype=torch.float64)
    # A floor point 2 m ahead of the base is 0.57 m below the camera (y down) and 1.88 m ahead.
    p = T_rf[:3, :3] @ torch.tensor([2.0, 0.0, 0.0], dtype=torch.float64) + T_rf[:3, 3]
    assert torch.allclose(p, torch.tensor([0.0, 0.57, 1.88], dtype=torch.float64))
    # A point to the robot's left is at negative x (x right) in the front lens.
    q = T_rf[:3, :3] @ torch.tensor([0.12, 1.0, 0.57], dtype=torch.float64) + T_rf[:3, 3]
    assert torch.allclose(q, torch.tensor([-1.0, 0.0, 0.0], dtype=torch.float64))
    # The back lens looks backwards: a point behind the robot is in front of it, y unchanged.
    behind = rig.T_rb(dtype=torch.float64)[:3, :3] @ torch.tensor([-3.0, 0.0, 0.0], dtype=torch.float64)
    behind = behind + rig.T_rb(dtype=torch.float64)[:3, 3]
    assert float(behind[2]) == pytest.approx(3.12) and float(behind[1]) == pytest.approx(0.57)
    assert torch.allclose(T_fb @ T_fb, torch.eye(4, dtype=torch.float64))
    with pytest.raises(ValueError, match="h_cam"):
        CameraRig(h_cam=-1.0)


def test_camera_motion_moves_static_points_consistently():
    rig = CameraRig()
    robot_pose = se2_to_matrix(torch.tensor([[0.4, 0.1, 0.3]], dtype=torch.float64))  # B in A
    T_AB = rig.camera_motion(robot_pose)
    world_in_A = torch.tensor([[2.0], [0.5], [0.3]], dtype=torch.float64)  # robot frame A
    T_rf = rig.T_rf(dtype=torch.float64)
    in_Af = T_rf[:3, :3] @ world_in_A + T_rf[:3, 3:]
    in_Bf = transform_points(T_AB, in_Af.unsqueeze(0))[0]
    in_B_robot = invert_transform(robot_pose)[0]
    expected = T_rf[:3, :3] @ (in_B_robot[:3, :3] @ world_in_A + in_B_robot[:3, 3:]) + T_rf[:3, 3:]
    assert torch.allclose(in_Bf, expected, atol=1e-12)


def test_footprint_disc():
    disc = footprint_disc(0.5, 1400)
    assert disc.shape == (1400, 3)
    r = disc[:, :2].norm(dim=1)
    assert float(r.max()) <= 0.25 + 1e-6 and torch.all(disc[:, 2] == 0)
    # Uniform: half the points within radius 0.25 / sqrt(2).
    assert abs(float((r < 0.25 / math.sqrt(2)).float().mean()) - 0.5) < 0.01


def test_footprint_projects_below_horizon_at_floor_height():
    rig = CameraRig(h_cam=0.57, l_cam=0.12)
    lens = Lens.from_fov("equidistant", 180.0)
    cam = axisymmetric_from_lens(lens, 32)
    # Robot driving forward 0.1 m per step; steps -5..5 around A.
    poses = torch.stack([torch.tensor([0.1 * k, 0.0, 0.0]) for k in range(-5, 6)]).unsqueeze(0)
    pts_r = footprint_points(poses, footprint_disc())
    T_rf = rig.T_rf()
    pts_f = transform_points(T_rf.unsqueeze(0), pts_r)
    h, w = 128, 128
    depth, mask = sparse_depth(cam, pts_f, h, w)
    assert mask.any()
    rows = mask[0, 0].nonzero()[:, 0]
    assert bool((rows > h // 2).all()), "floor points must land below the horizon"
    # Back-projecting the sparse depth lands on the floor: Y = h_cam (camera y points down). Close to
    # the camera the floor is seen at grazing angles near the rim, where a pixel's quantisation
    # moves Y a lot, so compare where the floor is at least 0.4 m ahead.
    pts = cam.backproject(depth)[0]
    ahead = mask[0, 0] & (depth[0, 0] > 0.4)
    rel = (pts[1][ahead] - 0.57).abs() / 0.57
    assert int(ahead.sum()) > 100
    assert float(rel.median()) < 0.02 and float(rel.max()) < 0.1
    # Nearest point wins: the depth equals the smallest Z among points in each pixel.
    uv, valid = cam.project(pts_f.unsqueeze(-1))
    col = ((uv[0, :, 0, 0] + 1) * w / 2).floor().long()
    row = ((uv[0, :, 0, 1] + 1) * h / 2).floor().long()
    sel = valid[0, 0, :, 0]
    r0, c0 = int(row[sel][0]), int(col[sel][0])
    same = sel & (row == r0) & (col == c0)
    assert float(depth[0, 0, r0, c0]) == pytest.approx(float(pts_f[0, 2][same].min()))


def test_floor_z_puts_each_pixel_on_the_floor_where_d_bar_reads_short():
    """floor_z puts every downward pixel's point on the floor plane (y = h_cam, y down), as a function
    of the ray; the rasterised D_bar of the same floor (nearest point per pixel) reads short of it."""
    rig = CameraRig(h_cam=0.57, l_cam=0.12)
    lens = Lens.from_fov("equidistant", 180.0)
    cam = axisymmetric_from_lens(lens, 32)
    h = w = 64
    rays, valid = cam.rays(h, w)
    z, hits = floor_z(rays, rig.T_rf())
    below = valid & (rays[:, 1:2] > 0.05)  # rays that point down
    assert bool(hits[below].all()) and not bool(hits[valid & (rays[:, 1:2] < 0)].any())
    y = (rays * z)[:, 1:2]
    assert torch.allclose(y[hits], torch.full_like(y[hits], 0.57), atol=1e-5)
    assert bool((z[~hits] == 0).all())
    poses = torch.stack([torch.tensor([0.1 * k, 0.0, 0.0]) for k in range(-5, 6)]).unsqueeze(0)
    pts_f = transform_points(rig.T_rf().unsqueeze(0), footprint_points(poses, footprint_disc()))
    depth, mask = sparse_depth(cam, pts_f, h, w)
    far, near = mask & (depth > 0.4), mask & (depth < 0.1)
    assert int(far.sum()) > 20 and int(near.sum()) > 20
    ratio = depth / z.clamp_min(1e-9)
    # Every pixel holds many footprint points and the nearest wins, so D_bar reads the pixel's near
    # edge: a few per cent short where the floor is far, far more at grazing rays.
    assert 0.9 < float(ratio[far].median()) < 1.0
    assert float(ratio[near].median()) < 0.8
    # A function of the rays: a lens that bends a ray changes where it meets the floor.
    r = rays.clone().requires_grad_(True)
    floor_z(r, rig.T_rf())[0][hits].sum().backward()
    assert float(r.grad[:, 1:2][hits].abs().min()) > 0


def test_footprint_through_back_lens_when_reversing():
    rig = CameraRig()
    cam = axisymmetric_from_lens(Lens.from_fov("equidistant", 180.0), 32)
    poses = torch.tensor([[[-0.6, 0.0, 0.0], [-0.8, 0.0, 0.0]]])  # footprints behind the robot
    pts_b = transform_points(rig.T_rb().unsqueeze(0), footprint_points(poses, footprint_disc()))
    _, mask_b = sparse_depth(cam, pts_b, 64, 64)
    pts_f = transform_points(rig.T_rf().unsqueeze(0), footprint_points(poses, footprint_disc()))
    _, mask_f = sparse_depth(cam, pts_f, 64, 64)
    assert mask_b.sum() > 50 and mask_f.sum() == 0


def test_bad_input():
    with pytest.raises(ValueError, match=r"v: expected shape \(B, K\)"):
        integrate_trajectory(torch.ones(3), torch.ones(3), 0.1)
    with pytest.raises(ValueError, match="omega: expected finite"):
        integrate_trajectory(torch.ones(1, 3), torch.tensor([[0.0, float("nan"), 0.0]]), 0.1)
    with pytest.raises(ValueError, match=r"T: expected shape \(B, 4, 4\)"):
        transform_points(torch.eye(4), torch.ones(1, 3, 2))
    with pytest.raises(ValueError, match=r"points: expected shape \(1, 3, ...\)"):
        transform_points(torch.eye(4).unsqueeze(0), torch.ones(1, 4, 2))
    with pytest.raises(ValueError, match=r"poses: expected shape \(B, K, 3\)"):
        footprint_points(torch.ones(2, 3), footprint_disc())
    cam = AxisymmetricCamera.from_network(torch.rand(1, 68))
    with pytest.raises(ValueError, match=r"points: expected shape \(1, 3, N\)"):
        sparse_depth(cam, torch.ones(1, 3, 4, 4), 8, 8)


def test_relative_pose_errors_split_a_robot_turn_from_tilt():
    from depth360.metrics import relative_pose_errors

    rig = CameraRig()
    # The robot turns 20 degrees while driving 0.3 m; the prediction turns 15 degrees and drives 0.6 m.
    turn = math.radians(20.0)
    ref = rig.camera_motion(se2_to_matrix(torch.tensor([[0.3, 0.0, turn]], dtype=torch.float64)))
    pred = rig.camera_motion(
        se2_to_matrix(torch.tensor([[0.6, 0.0, math.radians(15.0)]], dtype=torch.float64))
    )
    e = relative_pose_errors(pred, ref)
    assert float(e["target_yaw_deg"].abs()) == pytest.approx(20.0)
    assert float(e["yaw_deg"]) == pytest.approx(5.0) and float(e["tilt_deg"]) == pytest.approx(0.0, abs=1e-9)
    assert float(e["rotation_deg"]) == pytest.approx(5.0)
    assert float(e["translation_ratio"]) == pytest.approx(float(pred[0, :3, 3].norm() / ref[0, :3, 3].norm()))
    # A pitch of the lens (about its x axis) is tilt, not yaw.
    pitched = pose_from_axis_angle(torch.tensor([[0.05, 0.0, 0.0]], dtype=torch.float64), torch.zeros(1, 3))
    e = relative_pose_errors(pitched @ ref, ref)
    assert float(e["tilt_deg"]) == pytest.approx(math.degrees(0.05)) and float(e["yaw_deg"]) < 1e-9
    assert torch.isnan(
        relative_pose_errors(ref, torch.eye(4, dtype=torch.float64)[None])["translation_ratio"]
    )
    with pytest.raises(ValueError, match="pred, target"):
        relative_pose_errors(ref[:, :3], ref[:, :3])


def test_panorama_reads_each_direction_from_the_lens_that_sees_it():
    """A frame whose pixels hold their own ray direction (in the front lens's frame) has a panorama
    that holds the panorama's directions: the lens choice, the back lens's turn and the projection
    all agree; and a yaw turn of the rig is a shift of the panorama's columns."""
    from depth360.geometry.panorama import panorama_grids, panorama_rays, panorama_view
    from depth360.geometry.transforms import rotation_y
    from depth360.module import Depth360Module

    lens = {"family": "equidistant", "fx": 0.591, "fy": 0.591, "cx": 0.03, "cy": -0.02, "fov_deg": 190.0}
    known = {"front": lens, "back": {**lens, "cx": -0.02, "cy": 0.01}}
    m = Depth360Module(lens_size=(128, 128), camera={"model": "known", "known": known}, pose_input="panorama")
    cams = m.predict_cameras(None, 1)
    R_fb = m.T_fb[:3, :3]
    frame = []
    for lens_index, cam in enumerate(cams):
        rays, _ = cam.rays(128, 128)
        d = rays / torch.linalg.vector_norm(rays, dim=1, keepdim=True)
        frame.append(torch.einsum("ji,bjhw->bihw", R_fb, d) if lens_index else d)  # back -> front frame
    size = (64, 128)
    pano = panorama_view(torch.stack(frame, 1), panorama_grids(cams, R_fb, size))
    want = panorama_rays(*size)
    err = torch.linalg.vector_norm(pano[0] - want, dim=0)
    assert float(err.median()) < 0.01 and float(err.quantile(0.99)) < 0.05, (err.median(), err.max())
    torch.testing.assert_close(torch.linalg.vector_norm(want, dim=0), torch.ones(size))
    assert float(want[2, 32, 64]) > 0.99 and float(want[0, 32, 96]) > 0.99  # ahead; 90 deg to the right
    # A turn by k columns' longitude about the y axis moves every direction k columns.
    k = 5
    turned = torch.einsum("ij,jhw->ihw", rotation_y(2 * math.pi * k / size[1]), want)
    torch.testing.assert_close(turned, want.roll(-k, dims=2), atol=1e-5, rtol=0)
