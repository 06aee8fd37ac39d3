"""Camera providers: one call per kind, buffers their own, the module and the deployable model share them."""

import pytest
import torch

from depth360.cameras import AxisymmetricCamera, HalfSphereCamera, PinholeCamera
from depth360.cameras.providers import HalfSphere, KnownCamera, LearnedCamera, Pinhole, camera_provider
from depth360.config import CameraConfig
from depth360.module import Depth360Module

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
    # Only the learned camera has weights; fixed cameras keep theirs as (non-persistent) buffers.
    assert bool(list(p.parameters())) is (kind is LearnedCamera)
    assert not p.state_dict() or kind is LearnedCamera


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


def test_checkpoints_with_the_old_camera_head_keys_load():
    torch.manual_seed(0)
    trained = Depth360Module(lens_size=(64, 64))
    old = {k.replace("camera.head.", "camera_head."): v for k, v in trained.state_dict().items()}
    assert any(k.startswith("camera_head.") for k in old)
    fresh = Depth360Module(lens_size=(64, 64))
    fresh.load_state_dict(old)
    for (k, a), b in zip(trained.state_dict().items(), fresh.state_dict().values()):
        assert torch.equal(a, b), k
