"""The LightningModule: every term is real and switchable, modes work, bad input is caught."""

import pytest
import torch

from depth360.module import Depth360Module, validate_batch

H = W = 64


def real_batch(b=2, n_lenses=2, n_src=1, seed=0):
    g = torch.Generator().manual_seed(seed)
    batch = {
        "target": torch.rand(b, n_lenses, 3, H, W, generator=g),
        "sources": torch.rand(b, n_src, n_lenses, 3, H, W, generator=g),
        "mask": torch.ones(b, n_lenses, 1, H, W, dtype=torch.bool),
        "source_offsets": torch.tensor([[2], [-3]])[:b]
        if n_src == 1
        else torch.tensor([[-1, 1]]).repeat(b, 1),
        "flipped": torch.tensor([False, True])[:b],
        "skipped": torch.zeros(b, dtype=torch.long),
    }
    if n_lenses == 2:
        batch["T_ref"] = torch.eye(4).repeat(b, n_src, 1, 1)
        batch["footprint_poses"] = torch.stack(
            [torch.tensor([0.1 * k, 0, 0.0]) for k in range(-5, 6)]
        ).repeat(b, 1, 1)
        batch["footprint_valid"] = torch.ones(b, 11, dtype=torch.bool)
    return batch


def sim_batch(b=2, seed=1):
    g = torch.Generator().manual_seed(seed)
    return {
        "image": torch.rand(b, 2, 3, H, W, generator=g),
        "depth": 1 + 3 * torch.rand(b, 2, 1, H, W, generator=g),
        "mask": torch.ones(b, 2, 1, H, W, dtype=torch.bool),
        "floor": torch.zeros(b, 2, 1, H, W, dtype=torch.bool),
        "flipped": torch.zeros(b, dtype=torch.bool),
        "skipped": torch.zeros(b, dtype=torch.long),
    }


def make(**kw):
    torch.manual_seed(0)
    m = Depth360Module(lens_size=(H, W), **kw)
    m.log = lambda *a, **k: None
    m.log_dict = lambda *a, **k: None
    return m


@pytest.fixture(scope="module")
def full():
    return make()


def test_full_objective_has_every_term_and_gradients(full):
    full.train()
    batch = {"real": real_batch(), "sim": sim_batch()}
    real, _ = full.real_losses(batch["real"])
    assert set(real) == {"J_bimg", "J_fcl", "J_lbl", "J_sm", "J_pose"}
    sim = full.sim_losses(batch["sim"])
    assert set(sim) == {"J_depth"}
    for v in {**real, **sim}.values():
        assert torch.isfinite(v) and float(v) >= 0
    full.zero_grad()
    full.training_step(batch, 0)["loss"].backward()
    missing = [n for n, p in full.named_parameters() if p.grad is None]
    assert missing == []


@pytest.mark.parametrize(
    ("switch", "term"),
    [("image", "J_bimg"), ("fcl", "J_fcl"), ("lbl", "J_lbl"), ("pose", "J_pose"), ("smooth", "J_sm")],
)
def test_each_term_switches_off(switch, term):
    m = make(loss={switch: False})
    m.train()
    real, _ = m.real_losses(real_batch())
    assert term not in real and len(real) == 4


def test_objective_weights():
    m = make(loss={"lambda_floor": 0.5, "lambda_depth": 2.0, "lambda_pose": 3.0, "lambda_smooth": 0.25})
    losses = {k: torch.tensor(1.0) for k in ("J_bimg", "J_depth", "J_fcl", "J_lbl", "J_pose", "J_sm")}
    assert float(m.objective(losses)) == pytest.approx(1 + 2 + 0.5 + 0.5 + 3 + 0.25)


def test_blending_uses_both_source_lenses_and_wo_blending_one():
    m = make()
    assert m.source_lenses(0) == [0, 1] and m.source_lenses(1) == [0, 1]
    m2 = make(loss={"blending": False})
    assert m2.source_lenses(0) == [0] and m2.source_lenses(1) == [1]
    batch = real_batch()
    m.eval(), m2.eval()
    with torch.no_grad():
        _, extras = m.real_losses(batch)
        _, extras2 = m2.real_losses(batch)
    assert extras["recon"].shape[2] == 2 and extras2["recon"].shape[2] == 1


def test_blending_never_loses_to_single_lens():
    """The per-pixel min over both source lenses is <= the same-lens error at every pixel."""
    m = make()
    m.eval()
    batch = real_batch()
    with torch.no_grad():
        blended, _ = m.real_losses(batch)
        m.loss_cfg.blending = False
        single, _ = m.real_losses(batch)
    assert float(blended["J_bimg"]) <= float(single["J_bimg"]) + 1e-6


def test_single_camera_mode_with_automask_and_pinhole():
    m = make(
        n_lenses=1,
        camera={"model": "pinhole", "pinhole": (1.16, 3.84, 0.0, 0.0)},
        loss={"automask": True, "depth": False, "fcl": False, "lbl": False, "pose": False},
    )
    m.train()
    batch = real_batch(n_lenses=1, n_src=2)
    real, extras = m.real_losses(batch)
    assert set(real) == {"J_bimg", "J_sm"}
    assert extras["recon"].shape[1:3] == (1, 2)
    # Auto-masking: when the sources equal the target, identity wins and the loss is ~0.
    batch["sources"] = batch["target"].unsqueeze(1).repeat(1, 2, 1, 1, 1, 1)
    real2, _ = m.real_losses(batch)
    assert float(real2["J_bimg"]) < 1e-3


@pytest.mark.parametrize("model", ["learned", "known", "half_sphere"])
def test_camera_models(model):
    known = {
        "front": {"family": "equidistant", "fx": 0.6366, "fy": 0.6366, "cx": 0.05, "cy": 0.0},
        "back": {"family": "equidistant", "fx": 0.6366, "fy": 0.6366, "cx": -0.02, "cy": 0.0},
    }
    m = make(camera={"model": model, "known": known if model == "known" else None})
    cams = m.predict_cameras(
        torch.randn(4, 512, 2, 2) if model == "learned" else None, 2, torch.tensor([False, True])
    )
    assert len(cams) == 2 and all(c.batch_size == 2 for c in cams)
    if model == "known":
        # The mirrored sample's principal point is mirrored too (horizontal flip augmentation).
        assert torch.allclose(cams[0].o[1, 0], -cams[0].o[0, 0])
        assert torch.allclose(cams[0].o[0, 1], cams[0].o[1, 1])


def test_footprint_depth_through_learned_camera(full):
    batch = real_batch()
    cams = full.predict_cameras(torch.zeros(4, 512, 2, 2), 2)
    gt, mask = full.footprint_depth(batch["footprint_poses"], batch["footprint_valid"], 0, cams[0])
    assert mask.any() and bool((gt[mask] > 0).all())
    # Invalid footprint steps contribute nothing.
    none, mask_none = full.footprint_depth(
        batch["footprint_poses"], torch.zeros_like(batch["footprint_valid"]), 0, cams[0]
    )
    assert not mask_none.any()


def test_pose_ordering_matches_monodepth2(full):
    full.eval()
    a, b = torch.rand(2, 2, 3, H, W), torch.rand(2, 2, 3, H, W)
    with torch.no_grad():
        T_fwd = full.predict_pose(a, b, torch.tensor([1, 1]))
        T_bwd = full.predict_pose(b, a, torch.tensor([-1, -1]))
    # The net sees (a, b) in both calls; the backward transform is the inverse.
    assert torch.allclose(T_fwd @ T_bwd, torch.eye(4).expand(2, 4, 4), atol=1e-5)


def test_nan_in_batch_is_named():
    batch = {"real": real_batch()}
    batch["real"]["sources"][0, 0, 0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match=r"batch\.real\.sources: expected finite"):
        validate_batch(batch)


def test_unknown_config_keys_are_rejected():
    with pytest.raises(ValueError, match=r"loss: unknown key\(s\) \['lambda_flor'\]"):
        make(loss={"lambda_flor": 0.1})
    with pytest.raises(ValueError, match="camera.model"):
        make(camera={"model": "fisheye"})
    with pytest.raises(ValueError, match="lens_size"):
        Depth360Module(lens_size=(60, 64))


def _grad_mass(module: torch.nn.Module) -> float:
    """The summed absolute gradient over ``module``'s parameters (0 where none reached them)."""
    return sum(float(p.grad.abs().sum()) for p in module.parameters() if p.grad is not None)


@pytest.mark.parametrize("through_camera", [False, True])
def test_lower_boundary_reaches_the_camera_only_when_asked(through_camera):
    """J_lbl bounds depth; through the camera it could be lowered by lifting all rays instead."""
    m = make(loss={"fcl": False, "lbl_camera_grad": through_camera})
    m.train()
    batch = real_batch()
    # Depth far beyond the floor everywhere below the horizon, so J_lbl is active.
    with torch.no_grad():
        for p in m.depth_decoder.parameters():
            p.zero_()
    losses, _ = m.real_losses(batch)
    assert float(losses["J_lbl"]) > 0
    m.zero_grad()
    losses["J_lbl"].backward()
    assert _grad_mass(m.depth_decoder) > 0
    assert (_grad_mass(m.camera) > 0) == through_camera


@pytest.mark.parametrize("target", ["raster", "ray"])
@pytest.mark.parametrize("through_camera", [False, True])
def test_footprint_term_reaches_the_camera_only_when_asked(through_camera, target):
    """J_fcl's D_bar is rasterised through the camera without gradient (``raster``) or is where each
    footprint pixel's ray meets the floor (``ray``); its camera gradient is a switch, and without it
    J_fcl trains depth alone, unchanged."""
    loss = {"lbl": False, "image": False, "smooth": False, "fcl_target": target}
    modules, losses = {}, {}
    for grad in (through_camera, not through_camera):
        modules[grad] = m = make(loss={**loss, "fcl_camera_grad": grad}, depth_output="range")
        m.train()
        losses[grad] = m.real_losses(real_batch())[0]["J_fcl"]
    assert float(losses[through_camera].detach()) > 0
    assert torch.allclose(losses[True], losses[False])  # the switch changes the gradient, not the value
    m = modules[through_camera]
    m.zero_grad()
    losses[through_camera].backward()
    assert _grad_mass(m.depth_decoder) > 0
    assert (_grad_mass(m.camera) > 0) == through_camera


IMAGE_ONLY = {"depth": False, "fcl": False, "lbl": False, "pose": False, "automask": True}


def _j_bimg(loss: dict, batch: dict) -> torch.Tensor:
    m = make(loss=loss, pose_source="reference")
    torch.manual_seed(1)
    return m.real_losses(batch)[0]["J_bimg"], m


def test_pyramid_scales_warp_each_scale_at_its_own_resolution():
    batch = real_batch(n_src=2)
    # At scale 0 alone both modes are the same computation.
    up, _ = _j_bimg({**IMAGE_ONLY, "scales": (0,)}, batch)
    pyr, _ = _j_bimg({**IMAGE_ONLY, "scales": (0,), "image_scales": "pyramid"}, batch)
    torch.testing.assert_close(pyr, up)
    # A coarse scale compares images downsampled to its disparity's size, and its gradient reaches
    # that scale's disparity head.
    j3, m = _j_bimg({**IMAGE_ONLY, "scales": (3,), "image_scales": "pyramid"}, batch)
    j3.backward()
    assert m.depth_decoder.dispconv["3"].conv.weight.grad.abs().sum() > 0
    assert m.depth_decoder.dispconv["0"].conv.weight.grad is None
    from depth360.losses import pyramid_level

    depth = torch.full((2, 2, 1, H // 8, W // 8), 2.0)
    features, _ = m.predict_depth(batch["target"].flatten(0, 1))
    cams = m.predict_cameras(features[-1], 2, batch["flipped"])
    points, target_s, sources_s, mask_s, view, identity = pyramid_level(
        depth, cams, batch["target"], batch["sources"], batch["mask"], range_output=True, automask=True
    )
    # range output: every point lies at the predicted range along its ray
    ok = view[0][:, 0]
    torch.testing.assert_close(
        torch.linalg.vector_norm(points[0], dim=1)[ok], torch.full_like(points[0][:, 0][ok], 2.0)
    )
    assert points[0].shape == (2, 3, H // 8, W // 8) and target_s.shape == (2, 2, 3, H // 8, W // 8)
    assert sources_s.shape == (2, 2, 2, 3, H // 8, W // 8) and identity[0].shape == (2, 2, H // 8, W // 8)
    torch.testing.assert_close(target_s[0, 0, :, 0, 0], batch["target"][0, 0, :, :8, :8].mean((-2, -1)))
    assert bool(view[0].any()) and bool(mask_s.all())
    with pytest.raises(ValueError, match="image_scales"):
        make(loss={"image_scales": "nearest"})


def test_pose_input_scale_resizes_the_pose_nets_view():
    from depth360.nets.pose import pose_view

    images = torch.rand(2, 2, 3, H, W)
    full = pose_view(images)
    assert full.shape == (2, 3, H, 2 * W)
    assert torch.equal(pose_view(images, front_only=True), images[:, 0])
    half = pose_view(images, scale=0.5)
    assert half.shape == (2, 3, H // 2, W)
    torch.testing.assert_close(half[0, :, 0, 0], full[0, :, :2, :2].mean((-2, -1)))
    m = make(pose_input_scale=0.5)
    T = m.predict_pose(images, images, torch.tensor([1, -1]))
    assert T.shape == (2, 4, 4) and torch.isfinite(T).all()
    with pytest.raises(ValueError, match="pose_input_scale"):
        make(pose_input_scale=0.0)


def test_panorama_pose_input_reads_the_frame_through_the_lens_it_learns():
    """``model.pose_input=panorama``: f_pose sees one equirectangular view of the frame, read through
    the current lens without a gradient into it; cameras predicted from the image are refused."""
    images = torch.rand(2, 2, 3, H, W)
    m = make(pose_input="panorama", pose_input_scale=0.5, camera={"model": "learned_global"})
    m.train()
    seen = []
    m.pose_net.register_forward_pre_hook(lambda mod, args: seen.append(args[0].shape))
    T = m.predict_pose(images, images.flip(-1), torch.tensor([1, -1]))
    assert T.shape == (2, 4, 4) and torch.isfinite(T).all()
    assert seen == [(2, 3, H // 2, W)]  # one view, half of the 360 view's pixels: (H / 2, 2 W / 2)
    T.sum().backward()
    assert all(p.grad is None for p in m.camera.parameters())
    assert any(p.grad is not None for p in m.pose_net.parameters())
    with pytest.raises(ValueError, match="pose_input=panorama"):
        make(pose_input="panorama")  # the paper's head reads the image features
    with pytest.raises(ValueError, match="pose_input=panorama"):
        make(pose_input="panorama", n_lenses=1, camera={"model": "learned_global"})


def test_pose_warmup_trains_the_pose_net_alone_on_j_pose():
    """During ``optim.pose_warmup_steps`` the step is J_pose of f_pose alone: no depth is computed
    (the depth and camera networks get no gradient) and the simulator batch is not used."""
    # global_step is 0 without a trainer: inside the warm-up; no colour jitter, so a second call matches
    m = make(optim={"pose_warmup_steps": 1}, augment={"color_prob": 0.0})
    logged = {}
    m.log_dict = lambda d, **k: logged.update(d)
    m.train()
    batch = {"real": real_batch(), "sim": sim_batch()}
    batch["real"]["T_ref"][:, :, 2, 3] = 0.2  # a forward motion to learn
    out = m.training_step(batch, 0)
    assert set(logged) == {"train/J_pose"}
    expected = m.pose_warmup_losses(batch["real"])["J_pose"]
    assert torch.isclose(out["loss"], expected, rtol=1e-5)
    out["loss"].backward()
    assert all(p.grad is None for p in m.depth_encoder.parameters())
    assert all(p.grad is None for p in m.depth_decoder.parameters())
    assert all(p.grad is None for p in m.camera.parameters())
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in m.pose_net.parameters())
    with pytest.raises(ValueError, match="pose_warmup_steps"):
        make(optim={"pose_warmup_steps": 10}, pose_source="reference", loss={"pose": False})


def test_pose_net_held_after_its_warmup_when_asked():
    """``optim.pose_frozen_after_warmup``: the warm-up trains f_pose, the joint steps after it compute
    its poses without gradient (J_pose is still reported) while depth trains as before."""
    m = make(optim={"pose_warmup_steps": 1, "pose_frozen_after_warmup": True}, augment={"color_prob": 0.0})
    m.log_dict = lambda d, **k: None
    m.train()
    batch = {"real": real_batch(), "sim": sim_batch()}
    batch["real"]["T_ref"][:, :, 2, 3] = 0.2
    assert not m.optim_cfg.pose_frozen(m.global_step)  # global_step 0: inside the warm-up
    m.training_step(batch, 0)["loss"].backward()
    assert _grad_mass(m.pose_net) > 0
    m.zero_grad()
    m.optim_cfg.pose_warmup_steps = 0  # as if past it
    assert m.optim_cfg.pose_frozen(m.global_step)
    losses, _ = m.real_losses(batch["real"])
    assert "J_pose" in losses and not losses["J_pose"].requires_grad
    m.objective(losses).backward()
    assert _grad_mass(m.pose_net) == 0 and _grad_mass(m.depth_decoder) > 0
    with pytest.raises(ValueError, match="pose_frozen_after_warmup"):
        make(optim={"pose_frozen_after_warmup": True})


@pytest.mark.parametrize("image_scales", ["upsample", "pyramid"])
def test_checkpointed_j_bimg_has_the_same_loss_and_gradients(image_scales):
    """loss.checkpoint recomputes each scale's warps and errors in backward: J and every gradient
    equal the straightforward step's (learned camera, blending, auto-masking, two sources)."""
    batch = real_batch(n_src=2)
    grads, totals = [], []
    for checkpoint in (False, True):
        loss = {"checkpoint": checkpoint, "image_scales": image_scales, "automask": True, "depth": False}
        m = make(loss=loss, augment={"color_prob": 0.0})
        m.train()
        out = m.training_step({"real": batch}, 0)
        out["loss"].backward()
        totals.append(out["loss"].detach())
        grads.append({k: p.grad.clone() for k, p in m.named_parameters() if p.grad is not None})
    torch.testing.assert_close(totals[1], totals[0], rtol=1e-6, atol=0)
    assert grads[0].keys() == grads[1].keys() and any(k.startswith("camera") for k in grads[0])
    for k in grads[0]:
        torch.testing.assert_close(grads[1][k], grads[0][k], rtol=1e-4, atol=1e-9, msg=k)


def test_channels_last_networks_have_the_same_loss_and_gradients():
    """model.channels_last runs the networks' convolutions on NHWC tensors (oneDNN's faster kernels):
    the layout really is NHWC inside, J is the NCHW step's, and every gradient is as close to the
    float64 step's as the NCHW float32 step's is (batch norm's cancellations make some encoder
    gradients differ by a few per cent between any two float32 summation orders)."""

    def as_double(batch):
        return {
            k: as_double(v) if isinstance(v, dict) else v.double() if v.is_floating_point() else v
            for k, v in batch.items()
        }

    batch = {"real": real_batch(), "sim": sim_batch()}
    grads, totals = [], []
    for channels_last, double in ((False, True), (False, False), (True, False)):
        m = make(channels_last=channels_last, augment={"color_prob": 0.0})
        m = m.double() if double else m
        b = as_double(batch) if double else batch
        m.train()
        features = m.depth_encoder(b["real"]["target"][:, 0])
        nhwc = [
            f.is_contiguous(memory_format=torch.channels_last) and not f.is_contiguous() for f in features
        ]
        assert all(nhwc) == channels_last and any(nhwc) == channels_last
        out = m.training_step(b, 0)
        out["loss"].backward()
        totals.append(out["loss"].detach().double())
        grads.append({k: p.grad.double() for k, p in m.named_parameters() if p.grad is not None})
    torch.testing.assert_close(totals[2], totals[1], rtol=1e-5, atol=0)
    ref = grads[0]
    assert ref.keys() == grads[1].keys() == grads[2].keys()
    assert any(k.startswith("pose_net") for k in ref) and any(k.startswith("depth_decoder") for k in ref)

    def rel_err(g):
        return {k: float((g[k] - ref[k]).abs().max() / ref[k].abs().max()) for k in ref}

    nchw, nhwc = rel_err(grads[1]), rel_err(grads[2])
    assert max(nhwc.values()) <= 2 * max(nchw.values()), (max(nhwc.values()), max(nchw.values()))
    for k in ref:
        assert nhwc[k] <= max(4 * nchw[k], 1e-4), (k, nhwc[k], nchw[k])


def test_checkpointed_pose_net_has_the_same_step_and_batch_norm_statistics():
    """model.checkpoint_pose keeps only f_pose's input pairs and recomputes its activations in
    backward: the loss, every gradient and the running batch-norm statistics (updated once, not again
    by the recomputation) equal the plain step's, with less kept for backward."""
    batch = {"real": real_batch(n_src=2)}
    grads, totals, stats, kept = [], [], [], []
    for checkpoint_pose in (False, True):
        m = make(checkpoint_pose=checkpoint_pose, loss={"depth": False}, augment={"color_prob": 0.0})
        m.train()
        sizes = []
        keep = lambda t, s=sizes: s.append(t.numel()) or t  # noqa: E731
        with torch.autograd.graph.saved_tensors_hooks(keep, lambda t: t):
            out = m.training_step(batch, 0)
        out["loss"].backward()
        kept.append(sum(sizes))
        totals.append(out["loss"].detach())
        grads.append({k: p.grad.clone() for k, p in m.named_parameters() if p.grad is not None})
        stats.append({k: b.clone() for k, b in m.pose_net.named_buffers()})
    torch.testing.assert_close(totals[1], totals[0], rtol=1e-6, atol=0)
    assert grads[0].keys() == grads[1].keys() and any(k.startswith("pose_net") for k in grads[0])
    for k in grads[0]:
        torch.testing.assert_close(grads[1][k], grads[0][k], rtol=1e-5, atol=1e-9, msg=k)
    assert any(k.endswith("running_mean") for k in stats[0])
    for k in stats[0]:
        torch.testing.assert_close(stats[1][k], stats[0][k], rtol=0, atol=0, msg=k)
    assert kept[1] < 0.8 * kept[0], kept


def test_a_held_camera_starts_adams_state_when_released():
    """During ``optim.camera_warmup_steps`` the camera gets no gradient at the optimizer step (not a
    zero one), so Adam's first step after the hold is a first step: each camera weight moves by the
    rate. Zero gradients during the hold would count in Adam's bias correction (after 300 held steps
    the first released step moves 1.6 times the rate, the next ones up to 3.4 times)."""
    import types

    held = 300
    m = make(camera={"model": "learned_global"}, optim={"camera_warmup_steps": held, "lr": 1e-3})
    m.train()
    camera = list(m.camera.parameters())
    opt = torch.optim.Adam(camera, lr=1e-3)
    batch = {"real": real_batch()}
    m._trainer = types.SimpleNamespace(global_step=0, global_rank=0)
    m.training_step(batch, 0)["loss"].backward()
    assert all(p.grad is not None and not p.grad.any() for p in camera)  # in the graph (DDP), zero
    start = [p.detach().clone() for p in camera]
    for step in range(held):
        m._trainer.global_step = step
        for p in camera:
            p.grad = torch.zeros_like(p)
        m.on_before_optimizer_step(opt)
        assert all(p.grad is None for p in camera)
        opt.step()
    assert all(torch.equal(p, s) and p not in opt.state for p, s in zip(camera, start))
    m._trainer.global_step = held
    opt.zero_grad()
    m.training_step(batch, 0)["loss"].backward()
    m.on_before_optimizer_step(opt)
    grads = [p.grad.clone() for p in camera]
    opt.step()
    moved = torch.cat([(p - s).detach()[g.abs() > 1e-5].abs() for p, s, g in zip(camera, start, grads)])
    assert moved.numel() > 0 and torch.allclose(moved, torch.full_like(moved, 1e-3), rtol=1e-2), moved
    m._trainer = None


def test_the_rate_anneals_as_a_function_of_the_step_alone():
    """``optim.decay_steps``: each group's rate is the configured one times a half cosine from 1 at
    ``start`` to ``decay_final`` at ``end``, set at every optimizer step from the step alone. So a run
    forked from a checkpoint (whose optimizer carries the old, constant rates) anneals exactly as one
    trained straight through; ``decay_camera_only`` leaves the networks' rate alone."""
    import types

    for camera_only in (False, True):
        optim = {"lr": 1e-3, "camera_lr_scale": 4.0, "decay_steps": [100, 300], "decay_final": 0.1}
        m = make(camera={"model": "learned_global"}, optim={**optim, "decay_camera_only": camera_only})
        opt = m.configure_optimizers()
        groups = {g["name"]: g for g in opt.param_groups}
        assert set(groups) == {"networks", "camera"}
        for g in opt.param_groups:
            g["lr"] = 0.123  # as a checkpoint's optimizer state restores them
        m._trainer = types.SimpleNamespace(global_step=0, global_rank=0)
        for step, factor in [(0, 1.0), (100, 1.0), (200, 0.55), (300, 0.1), (5000, 0.1)]:
            m._trainer.global_step = step
            m.on_before_optimizer_step(opt)
            assert groups["camera"]["lr"] == pytest.approx(4e-3 * factor), step
            assert groups["networks"]["lr"] == pytest.approx(1e-3 * (1.0 if camera_only else factor)), step
        m._trainer = None
    # Without decay_steps the rates are left as they are (a StepLR schedule or a checkpoint's).
    m = make(optim={"lr": 1e-3})
    opt = m.configure_optimizers()
    opt.param_groups[0]["lr"] = 0.5
    m._trainer = types.SimpleNamespace(global_step=10, global_rank=0)
    m.on_before_optimizer_step(opt)
    assert opt.param_groups[0]["lr"] == 0.5
    m._trainer = None


@pytest.mark.parametrize(
    "optim, field",
    [
        ({"decay_steps": [300, 100]}, "decay_steps"),
        ({"decay_steps": [100]}, "decay_steps"),
        ({"decay_steps": [100, 200], "step_size": 5}, "step_size"),
        ({"decay_steps": [100, 200], "decay_final": 1.5}, "decay_final"),
    ],
)
def test_a_bad_decay_is_refused_by_name(optim, field):
    with pytest.raises(ValueError, match=f"model.optim.{field}"):
        make(optim=optim)
