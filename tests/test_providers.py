"""Camera providers: one call per kind, buffers their own, the module and the deployable model share them."""

import pytest
import torch

from depth360.cameras import AxisymmetricCamera, HalfSphereCamera, ParametricCamera, PinholeCamera
from depth360.cameras.providers import (
    GlobalCamera,
    GlobalParametricCamera,
    HalfSphere,
    KnownCamera,
    LearnedCamera,
    Pinhole,
    camera_provider,
)
from depth360.config import CameraConfig
from depth360.metrics import MeanCamera
from depth360.module import Depth360Module
from depth360.nets import flip_params

KNOWN = {
    "front": {"family": "equidistant", "fx": 0.6366, "fy": 0.6366, "cx": 0.05, "cy": 0.0},
    "back": {"family": "equidistant", "fx": 0.6366, "fy": 0.6366, "cx": -0.02, "cy": 0.0},
}


def provider(n_lenses=2, **cfg):
    return camera_provider(CameraConfig(**cfg), n_lenses, (64, 64))


@pytest.mark.parametrize(
    ("cfg", "kind", "camera"),
    [
        ({"model": "learned"}, LearnedCamera, AxisymmetricCamera),
        ({"model": "learned_global"}, GlobalCamera, AxisymmetricCamera),
        ({"model": "learned_ucm"}, GlobalParametricCamera, ParametricCamera),
        ({"model": "learned_eucm"}, GlobalParametricCamera, ParametricCamera),
        ({"model": "learned_ds"}, GlobalParametricCamera, ParametricCamera),
        ({"model": "known", "known": KNOWN}, KnownCamera, AxisymmetricCamera),
        ({"model": "half_sphere"}, HalfSphere, HalfSphereCamera),
        ({"model": "pinhole", "pinhole": (1.1, 3.5, 0.01, 0.0)}, Pinhole, PinholeCamera),
    ],
)
def test_each_model_has_its_provider(cfg, kind, camera):
    p = provider(**cfg)
    assert isinstance(p, kind) and p.uses_features is (kind is LearnedCamera)
    features = torch.randn(6, 512, 2, 2) if kind is LearnedCamera else None
    cams = p(features, 3, torch.tensor([False, True, False]))
    assert len(cams) == 2 and all(isinstance(c, camera) and c.batch_size == 3 for c in cams)
    # Only learned cameras have weights; fixed cameras keep theirs as (non-persistent) buffers.
    learned = cfg["model"].startswith("learned")
    assert bool(list(p.parameters())) is learned
    assert bool(p.state_dict()) is learned
    # Cameras that can be compared with a true lens are averaged over a test set by their vector.
    if p.vector_size is not None:
        mean = MeanCamera(2, p.vector_size)
        mean.update(cams)
        assert all(type(m) is camera and m.batch_size == 1 for m in mean.compute())


@pytest.mark.parametrize("model", ["learned_global", "learned_ucm", "learned_eucm", "learned_ds"])
def test_global_cameras_start_mid_range_mirror_their_principal_point_and_learn(model):
    """A global lens: one camera per lens for every image, mirrored with the image, trained by the loss."""
    p = provider(model=model)
    head_initial = provider(model="learned")(torch.zeros(2, 512, 2, 2), 1)[0]
    cams = p(None, 3, torch.tensor([False, True, False]))
    rays = [c.rays(16, 16)[0] for c in cams]
    # Same camera for every unmirrored image and for both lenses at the start.
    assert torch.equal(rays[0][0], rays[0][2]) and torch.equal(rays[0][0], rays[1][0])
    # The start is the head's mid-range lens: 90 degrees on the unit circle, the optical axis centred.
    ref = head_initial.rays(16, 16)[0][0]
    unit = lambda r: r / r.norm(dim=0, keepdim=True)  # noqa: E731
    angle = torch.rad2deg(torch.acos((unit(ref) * unit(rays[0][0])).sum(0).clamp(-1, 1))).detach()
    assert float(angle.max()) < (0.1 if model == "learned_global" else 20.0)
    # A mirrored sample sees the mirrored camera: its rays are the unmirrored ones with u -> -u.
    with torch.no_grad():
        next(iter(p.parameters())).add_(0.05 * torch.randn_like(next(iter(p.parameters()))))
    cams = p(None, 2, torch.tensor([False, True]))
    r, _ = cams[0].rays(16, 16)
    mirrored = torch.flip(r[0], dims=[-1]) * torch.tensor([-1.0, 1.0, 1.0]).view(3, 1, 1)
    torch.testing.assert_close(r[1], mirrored, atol=1e-4, rtol=1e-4)
    # Gradient reaches the parameters, and a frozen camera passes none.
    for frozen in (False, True):
        p.zero_grad()
        sum(c.rays(8, 8)[0].sum() for c in p(None, 2, frozen=frozen)).backward()
        g = sum(float(q.grad.abs().sum()) for q in p.parameters())
        assert (g == 0) is frozen


def test_head_flip_modes():
    """``image`` (the paper) uses the head's prediction for a mirrored image as it is; ``mirror_o``
    mirrors its o_x, so the head always predicts the lens's own camera (and flip averaging at
    evaluation averages two estimates of the same camera)."""
    torch.manual_seed(0)
    paper, mirror = (
        provider(model="learned", flip_mode="image"),
        provider(model="learned", flip_mode="mirror_o"),
    )
    mirror.load_state_dict(paper.state_dict())
    with torch.no_grad():
        paper.head.fc[-1].bias[-2] = 1.0  # an off-centre o_x
        mirror.head.fc[-1].bias[-2] = 1.0
    features = torch.randn(4, 512, 2, 2)
    flipped = torch.tensor([False, True])
    a, b = paper(features, 2, flipped), mirror(features, 2, flipped)
    # Unmirrored samples: the same camera; mirrored ones: o_x mirrored under mirror_o only.
    assert torch.equal(a[0].o[0], b[0].o[0])
    assert float(a[0].o[1, 0].detach()) > 0  # the paper keeps the prediction for the mirrored image
    torch.testing.assert_close(b[0].o[1, 0], -a[0].o[1, 0])
    torch.testing.assert_close(b[0].b, a[0].b)
    # Flip averaging with the same features for both views: mirror_o returns the prediction itself,
    # the paper's rule averages it with its mirror (o_x -> 0).
    p = mirror.head(features)
    avg_mirror = mirror(features, 2, None, features)
    avg_paper = paper(features, 2, None, features)
    torch.testing.assert_close(avg_mirror[0].o[:, 0], -1.0 + 2.0 * p.view(2, 2, -1)[:, 0, -2])
    torch.testing.assert_close(avg_paper[0].o[:, 0], torch.zeros(2), atol=1e-6, rtol=0)
    assert torch.equal(flip_params(flip_params(p)), p)
    with pytest.raises(ValueError, match="camera.flip_mode"):
        CameraConfig(flip_mode="both")
    with pytest.raises(ValueError, match="camera.model: expected one of learned, learned_global"):
        CameraConfig(model="learned_kb")


def test_known_camera_is_the_calibrated_lens_and_mirrors_with_the_image():
    p = provider(model="known", known=KNOWN)
    cams = p(None, 2, torch.tensor([False, True]))
    assert torch.allclose(cams[0].o[1, 0], -cams[0].o[0, 0]) and torch.allclose(
        cams[0].o[0, 1], cams[0].o[1, 1]
    )
    # Each lens its own principal point (Part I's offset o: -c_x in the model's convention).
    assert float(cams[0].o[0, 0]) == pytest.approx(-0.05, abs=1e-4)
    assert float(cams[1].o[0, 0]) == pytest.approx(0.02, abs=1e-4)
    # The buffers follow the module's dtype (as the rig's transforms do).
    assert p.double()(None, 1)[0].b.dtype == torch.float64
    with pytest.raises(ValueError, match=r"missing lens\(es\) \['back'\]"):
        provider(model="known", known={"front": KNOWN["front"]})


def test_pinhole_fixed_or_per_sample_intrinsics():
    fixed = provider(n_lenses=1, model="pinhole", pinhole=(1.1, 3.5, 0.01, 0.0))
    (cam,) = fixed(None, 2, torch.tensor([False, True]))
    assert cam.K[0, 0, 0] == pytest.approx(1.1) and cam.K[0, 0, 2] == pytest.approx(0.01)
    assert cam.K[1, 0, 2] == pytest.approx(-0.01)  # mirrored principal point
    per_sample = provider(n_lenses=1, model="pinhole", pinhole_from_batch=True)
    intrinsics = torch.tensor([[[1.1, 3.5, 0.01, -0.02]], [[1.2, 3.9, 0.0, 0.03]]])
    (cam,) = per_sample(None, 2, torch.tensor([True, False]), intrinsics=intrinsics)
    assert torch.allclose(cam.K[:, 0, 0], torch.tensor([1.1, 1.2]))
    assert torch.allclose(cam.K[:, 1, 2], torch.tensor([-0.02, 0.03]))
    assert torch.allclose(cam.K[:, 0, 2], torch.tensor([-0.01, 0.0]))
    with pytest.raises(ValueError, match="batch.intrinsics"):
        per_sample(None, 2)


def test_frozen_learned_camera_stays_in_the_graph_with_zero_gradient():
    p = provider(model="learned")
    features = torch.randn(2, 512, 2, 2)
    for frozen in (False, True):
        p.zero_grad()
        cams = p(features, 1, frozen=frozen)
        sum(c.b.sum() + c.h.sum() for c in cams).backward()
        grads = [q.grad for q in p.parameters()]
        assert all(g is not None for g in grads)
        assert (sum(float(g.abs().sum()) for g in grads) == 0) is frozen


def test_module_and_deploy_use_the_provider():
    from depth360.inference import Depth360Deploy

    torch.manual_seed(0)
    m = Depth360Module(lens_size=(64, 64), camera={"model": "known", "known": KNOWN}).eval()
    assert isinstance(m.camera, KnownCamera)
    deploy = Depth360Deploy(m)
    assert deploy.camera is m.camera
    image = torch.rand(1, 3, 64, 128)
    with torch.no_grad():
        out = dict(zip(deploy.output_names, deploy(image)))
    assert torch.equal(out["o"][0], m.camera.o)


@pytest.mark.parametrize("model", ["learned_global", "learned_ds"])
def test_deploy_outputs_global_cameras(model):
    from depth360.inference import Depth360Deploy, reference_outputs

    torch.manual_seed(0)
    m = Depth360Module(lens_size=(64, 64), camera={"model": model}).eval()
    deploy = Depth360Deploy(m)
    image = torch.rand(2, 3, 64, 128)
    with torch.no_grad():
        out = dict(zip(deploy.output_names, deploy(image)))
    ref = reference_outputs(m, image)
    assert set(out) == set(ref)
    assert ("intrinsics" in out) is (model == "learned_ds")
    for k, v in ref.items():
        torch.testing.assert_close(out[k].to(v.dtype), v, msg=k)


def test_checkpoints_with_the_old_camera_head_keys_load():
    torch.manual_seed(0)
    trained = Depth360Module(lens_size=(64, 64))
    old = {k.replace("camera.head.", "camera_head."): v for k, v in trained.state_dict().items()}
    assert any(k.startswith("camera_head.") for k in old)
    fresh = Depth360Module(lens_size=(64, 64))
    fresh.load_state_dict(old)
    for (k, a), b in zip(trained.state_dict().items(), fresh.state_dict().values()):
        assert torch.equal(a, b), k


def test_predict_reports_a_parametric_lens_in_normalised_units_and_pixels():
    from depth360.predict import CameraAccumulator, camera_report

    p = provider(model="learned_ds")
    acc = CameraAccumulator(2)
    for _ in range(2):
        acc.update(p(None, 3))
    report = camera_report(acc, (128, 128), ("front", "back"))
    assert report["camera_model"] == "ds" and report["frames"] == 6
    ds = report["lenses"]["front"]["ds"]
    assert set(ds["normalised"]) == {"fx", "fy", "cx", "cy", "xi", "alpha"}
    assert ds["normalised"]["fx"] == pytest.approx(0.5) and ds["pixels"]["fx"] == pytest.approx(32.0)
    assert ds["pixels"]["cx"] == pytest.approx(63.5)  # the image centre in OpenCV pixel coordinates
    assert ds["pixels"]["alpha"] == pytest.approx(0.5)
