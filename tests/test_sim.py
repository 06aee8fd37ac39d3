"""depth360.sim: scenes, the tracer, the renderer and the multi-view consistency of what it renders."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from depth360.cameras import Lens, max_ray_angle_error
from depth360.geometry import CameraRig
from depth360.sim import (
    FisheyeRenderer,
    RobotBody,
    SceneConfig,
    Shading,
    TrajectoryConfig,
    build_sectors,
    generate_scene,
    noise_tile,
    plan_run,
    rig_rays,
    trace,
)
from depth360.sim.consistency import View, seam_error, warp_errors
from depth360.sim.trace import KIND_FLOOR, KIND_NONE, Sectors
from depth360.sim.writers import camera_dict

FRONT = Lens.from_fov("equidistant", 190.0, circle_radius=0.98, center=(0.02, -0.015))
BACK = Lens.from_fov("equidistant", 190.0, circle_radius=0.98, center=(-0.015, 0.012))
RIG = CameraRig()
LENSES = {"f": FRONT, "b": BACK}


@pytest.fixture(autouse=True)
def _one_thread():
    # Shared CI cores: torch's intra-op threads slow down badly when another process competes.
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="module")
def rays64():
    return rig_rays(FRONT, BACK, RIG, 64, 2, RobotBody())


def _random_dirs(n: int, seed: int = 0) -> torch.Tensor:
    d = torch.randn(n, 3, generator=torch.Generator().manual_seed(seed))
    return d / d.norm(dim=1, keepdim=True)


def test_same_seed_same_scene_different_seed_different_scene():
    a, b, c = generate_scene(5), generate_scene(5), generate_scene(6)
    assert np.array_equal(a.prisms, b.prisms)
    assert torch.equal(a.segments, b.segments) and torch.equal(a.materials, b.materials)
    assert torch.equal(a.lights, b.lights)
    assert a.prisms.shape != c.prisms.shape or not np.allclose(a.prisms, c.prisms)
    assert a.bounds != c.bounds


def test_scene_has_rooms_doors_furniture_lights():
    for seed in range(4):
        s = generate_scene(seed)
        kinds = s.prisms[:, 7]
        assert (kinds == 0).sum() >= 8, "walls"
        assert (kinds == 1).sum() >= 3, "lintels over doorways"
        assert (kinds == 2).sum() >= 3, "furniture"
        assert len(s.rooms) >= 5 and s.rooms[0].kind == "corridor"
        assert s.lights.shape[0] - 1 >= len(s.rooms)
        assert SceneConfig().ceiling[0] <= s.ceiling <= SceneConfig().ceiling[1]


def test_culled_trace_is_exact_and_closed():
    """Sector culling gives the first hits of testing every face; no camera ray escapes the scene."""
    scene = generate_scene(3)
    run = plan_run(scene, 30, TrajectoryConfig(), 3)
    dirs = _random_dirs(20000)
    n_seg, n_rect = scene.segments.shape[0], scene.rects.shape[0]
    for pose in run.poses[::10]:
        for z in (0.57, 1.7, -0.57):
            origin = torch.tensor([pose[0], pose[1], z], dtype=torch.float32)
            camera = build_sectors(scene, origin * torch.tensor([1.0, 1.0, -1.0])) if z < 0 else None
            sec = build_sectors(scene, origin)
            every = Sectors(
                sec.origin,
                sec.n,
                torch.arange(n_seg + 1).expand(sec.n, -1).contiguous(),
                torch.arange(n_rect + 1).expand(sec.n, -1).contiguous(),
                sec.seg,
                sec.rect,
                torch.full((sec.n,), n_seg),
                torch.full((sec.n,), n_rect),
            )
            if z > 0:
                hit, ref = trace(scene, sec, dirs), trace(scene, every, dirs)
                assert not bool((hit.kind == KIND_NONE).any()), "a ray left the scene"
                assert sec.seg_idx.shape[1] < n_seg / 4, "culling should prune most faces"
            else:
                # The floor's mirror: the camera rays that hit the floor, mirrored, from the floor on.
                primary = trace(scene, camera, dirs)
                on_floor = primary.kind == KIND_FLOOR
                up, t0 = dirs[on_floor] * torch.tensor([1.0, 1.0, -1.0]), primary.t[on_floor]
                assert len(up) > 1000
                hit = trace(scene, sec, up, t_min=t0, floor=False)
                ref = trace(scene, every, up, t_min=t0, floor=False)
            assert torch.allclose(hit.t, ref.t)
            assert torch.equal(hit.kind, ref.kind)
            assert torch.equal(hit.index, ref.index)


def test_camera_json_axisymmetric_matches_lens():
    cam = camera_dict(FRONT, BACK, RIG, 128)
    ax = cam["lenses"]["front"]["axisymmetric"]
    assert len(ax["b"]) == 33 and len(ax["h"]) == 33
    assert Lens.from_dict(cam["lenses"]["front"]["lens"]) == FRONT
    from depth360.cameras import AxisymmetricCamera

    model = AxisymmetricCamera(*(torch.tensor([ax[k]], dtype=torch.float64) for k in ("b", "h", "r", "o")))
    assert float(max_ray_angle_error(model, FRONT, 128, 128)) < 0.2


def test_rigid_mask(rays64):
    mask = rays64.mask
    s = 64
    assert mask.shape == (s, 2 * s)
    for lr, half in ((rays64.front, mask[:, :s]), (rays64.back, mask[:, s:])):
        body = ~torch.isinf(lr.body)
        assert bool(body.any()), "the robot body is visible"
        assert not bool((half & body).any())
        assert not bool((half & ~lr.valid).any())
        assert not bool((half & (lr.cos_axis <= 0)).any()), "beyond 90 degrees is masked"
        # The body sits at the bottom of the image circle.
        rows = body.nonzero()[:, 0].float()
        assert float(rows.mean()) > 0.7 * s
    # The back lens looks over the base, so it sees more of the body.
    assert (~torch.isinf(rays64.back.body)).sum() > (~torch.isinf(rays64.front.body)).sum()


def _views(renderer, rays, scene, run, idx, tile):
    out = []
    for i in idx:
        f = renderer.render(scene, tuple(run.poses[i]), tile)
        out.append(View(f.image.numpy(), f.depth.numpy(), f.floor.numpy(), rays.mask.numpy(), run.poses[i]))
    return out


@pytest.mark.parametrize("seed", [1, 12])
def test_multiview_consistency(rays64, seed):
    """Warping frame A by its GT depth and GT poses reproduces frame B (the ``sim`` domain)."""
    scene = generate_scene(seed)
    run = plan_run(scene, 8, TrajectoryConfig(), seed)
    renderer = FisheyeRenderer(rays64, Shading(reflection=0.3))
    views = _views(renderer, rays64, scene, run, (0, 2, 5), noise_tile(11))
    assert float(np.abs(run.poses[5, :2] - run.poses[0, :2]).sum()) > 0.05, "the robot moved"
    for a, b in (("f", "f"), ("b", "b"), ("f", "b"), ("b", "f")):
        for j in (1, 2):
            err = warp_errors(views[0], views[j], LENSES, RIG, a, b)
            # Same-lens pairs overlap widely; front/back only share the sides (if anything).
            assert a != b or err["n_depth"] > 300, (a, b, err)
            if err["n_depth"] > 20:
                assert err["depth_rel_median"] <= 0.01, (a, b, err)
            if err["n_photometric"] > 100:
                assert err["photometric"] <= 0.02, (a, b, err)
    # The check can fail: a wrong pose breaks it.
    wrong = View(
        views[1].image, views[1].depth, views[1].floor, views[1].mask, views[1].pose + [0.0, 0.0, 0.15]
    )
    err = warp_errors(views[0], wrong, LENSES, RIG, "f", "f")
    assert err["depth_rel_median"] > 0.01 or err["photometric"] > 0.02


def test_lens_seam_agrees():
    """Both lenses see the overlap ring of a 190-degree lens in the same colours."""
    rays = rig_rays(FRONT, BACK, RIG, 96, 2, RobotBody())
    renderer = FisheyeRenderer(rays, Shading(reflection=0.3))
    scene = generate_scene(4)
    run = plan_run(scene, 2, TrajectoryConfig(), 4)
    frame = renderer.render(scene, tuple(run.poses[0]), noise_tile(11))
    outside = torch.cat([~(lr.valid & torch.isinf(lr.body)) for lr in (rays.front, rays.back)], 1).numpy()
    img = frame.image.numpy()
    err = seam_error(img, outside, LENSES, RIG)
    assert err["n"] > 100
    assert err["seam"] <= 0.02, err
    # Control: the back image flipped left-right does not agree.
    flipped = img.copy()
    flipped[:, 96:] = img[:, 96:][:, ::-1]
    assert seam_error(flipped, outside, LENSES, RIG)["seam"] > 2 * err["seam"]


def test_reflection_only_changes_the_floor(rays64):
    scene = generate_scene(2)
    run = plan_run(scene, 2, TrajectoryConfig(), 2)
    tile = noise_tile(11)
    off = FisheyeRenderer(rays64, Shading(reflection=0.0)).render(scene, tuple(run.poses[0]), tile)
    on = FisheyeRenderer(rays64, Shading(reflection=0.6)).render(scene, tuple(run.poses[0]), tile)
    diff = (on.radiance - off.radiance).abs().sum(-1)
    floor = on.floor
    assert torch.equal(on.depth, off.depth)
    assert float(diff[floor].mean()) > 0.02
    # Away from floor pixels (and their neighbours, which share sub-samples) nothing changes.
    near_floor = torch.nn.functional.max_pool2d(floor.float()[None, None], 3, 1, 1)[0, 0] > 0
    assert float(diff[~near_floor].max()) < 1e-5


def test_textures_have_gradient_unless_disabled(rays64):
    """Surfaces are textured (few flat pixels); texture contrast 0 gives flat surfaces."""
    from depth360.sim import Palette

    renderer = FisheyeRenderer(rays64, Shading(reflection=0.0))
    ok = rays64.mask[:, 1:] & rays64.mask[:, :-1]
    stats = {}
    for contrast in (1.0, 0.0):
        # The palette changes only colours, not the layout, so both renders see the same geometry.
        scene = generate_scene(7, palette=Palette.for_domain("sim", contrast=contrast))
        pose = tuple(plan_run(scene, 2, TrajectoryConfig(), 7).poses[0])
        img = renderer.render(scene, pose, noise_tile(11)).image
        g = (img[:, 1:] - img[:, :-1]).abs().mean(-1)[ok]
        stats[contrast] = (float(g.mean()), float((g < 0.004).float().mean()))
    assert stats[1.0][0] > 1.3 * stats[0.0][0]
    assert stats[1.0][1] < 0.35, "large textureless areas"
    assert stats[0.0][1] > stats[1.0][1] + 0.1, "contrast 0 asks for textureless surfaces"


def test_wide_lens_masks_beyond_90_degrees():
    wide = Lens.from_fov("equidistant", 210.0, circle_radius=1.0)
    rays = rig_rays(wide, wide, RIG, 32, 1, RobotBody())
    theta = torch.acos(rays.front.cos_axis.clamp(-1, 1))
    assert bool((rays.front.valid & (theta > math.radians(95))).any()), "the lens sees beyond 90 degrees"
    assert not bool((rays.mask[:, :32] & (theta > math.pi / 2 + 1e-6)).any())


def test_run_is_collision_free_and_smooth():
    from depth360.sim.trajectory import clearance_map

    cfg = TrajectoryConfig()
    for seed in (0, 9):
        scene = generate_scene(seed)
        run = plan_run(scene, 120, cfg, seed)
        clear, (gx, gy) = clearance_map(scene)
        cols = ((run.poses[:, 0] - gx) / 0.1).astype(int)
        rows = ((run.poses[:, 1] - gy) / 0.1).astype(int)
        assert float(clear[rows, cols].min()) >= cfg.robot_radius
        dt = 1.0 / cfg.fps
        assert float(np.abs(np.diff(run.v)).max()) <= cfg.accel * dt + 1e-6
        assert float(np.abs(np.diff(run.omega)).max()) <= cfg.ang_accel * dt + 1e-6
        assert run.v.min() >= 0 and run.v.max() <= cfg.v_max + 1e-9
        assert np.linalg.norm(np.diff(run.poses[:, :2], axis=0), axis=1).sum() > 3.0, "the robot travels"


def test_floor_mask_matches_geometry(rays64):
    scene = generate_scene(3)
    run = plan_run(scene, 2, TrajectoryConfig(), 3)
    frame = FisheyeRenderer(rays64, Shading()).render(scene, tuple(run.poses[0]), noise_tile(11))
    # A floor pixel's depth puts its point at z = 0 (camera y = h_cam below the lens centre).
    s = 64
    dirs = rays64.front.dirs.reshape(-1, 3)
    depth = frame.depth[:, :s].reshape(-1)
    floor = frame.floor[:, :s].reshape(-1) & (depth > 0)
    t = depth / rays64.front.cos_axis.reshape(-1)
    z = RIG.h_cam + t * dirs[:, 2]
    assert int(floor.sum()) > 50
    assert float(z[floor].abs().max()) < 1e-3
    # No pixel sees below the floor (e.g. under a wall).
    assert float(z[~floor & (depth > 0)].min()) > -1e-4
    assert int((frame.floor[:, :s] & ~rays64.front.valid).sum()) == 0


def test_presets_can_start_from_another_preset(tmp_path, monkeypatch):
    """The lens-recovery presets are the ladder's scenes through another true lens (a ``defaults`` list)."""
    from depth360.sim import config as sim_config

    ladder, equisolid = sim_config.compose("ladder"), sim_config.compose("ladder_equisolid")
    assert equisolid.name == "ladder_equisolid" and equisolid.camera.front.family == "equisolid"
    assert equisolid.domains == ladder.domains and ladder.camera.front.family == "equidistant"
    assert sim_config.spec_from_config(equisolid) is not None
    # A loop in the defaults is named, not followed forever.
    (tmp_path / "preset").mkdir()
    (tmp_path / "preset" / "a.yaml").write_text("defaults: [b, _self_]\nname: a\n")
    (tmp_path / "preset" / "b.yaml").write_text("defaults: [a]\nname: b\n")
    monkeypatch.setattr(sim_config, "CONF_DIR", tmp_path)
    with pytest.raises(ValueError, match="a -> b -> a"):
        sim_config.preset_layers("a")
