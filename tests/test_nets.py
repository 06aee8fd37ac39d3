"""Networks: shapes and ranges, weight loading, pose ordering, the camera head and flip averaging,
gradients, bad input."""

import math

import pytest
import torch
from torchvision import models

from depth360.cameras import AxisymmetricCamera
from depth360.nets import (
    CameraHead,
    DepthDecoder,
    PoseDecoder,
    PoseNet,
    ResnetEncoder,
    depth_to_disp,
    disp_to_depth,
    flip_params,
)
from depth360.nets.layers import Conv3x3, elu

SIZES = [(64, 64), (64, 128)]
BATCH = 2
N_B = 32


def images(h, w, n=1, batch=BATCH):
    return torch.rand(batch, 3 * n, h, w)


def assert_all_grads(module):
    missing = [name for name, p in module.named_parameters() if p.grad is None]
    assert not missing, f"parameters without gradient: {missing}"
    assert all(bool(torch.isfinite(p.grad).all()) for p in module.parameters())


# ---------------------------------------------------------------------------------------- encoder
@pytest.mark.parametrize("hw", SIZES)
@pytest.mark.parametrize(
    "num_layers, channels", [(18, [64, 64, 128, 256, 512]), (50, [64, 256, 512, 1024, 2048])]
)
def test_encoder_feature_shapes(hw, num_layers, channels):
    h, w = hw
    enc = ResnetEncoder(num_layers)
    assert enc.num_ch_enc == channels
    feats = enc(images(h, w))
    assert len(feats) == 5
    for i, (f, c) in enumerate(zip(feats, channels)):
        stride = 2 ** (i + 1)
        assert tuple(f.shape) == (BATCH, c, h // stride, w // stride)


def test_resnet34_channels():
    assert ResnetEncoder(34).num_ch_enc == [64, 64, 128, 256, 512]


def test_encoder_is_torchvision_trunk_on_monodepth2_normalised_input():
    enc = ResnetEncoder(18).eval()
    ref = models.resnet18(weights=None).eval()
    ref.load_state_dict(enc.state_dict(), strict=False)  # fc stays random, unused here
    x = images(64, 96 + 32)
    with torch.no_grad():
        y = (x - 0.45) / 0.225
        y = ref.layer4(ref.layer3(ref.layer2(ref.layer1(ref.maxpool(ref.relu(ref.bn1(ref.conv1(y))))))))
        torch.testing.assert_close(enc(x)[-1], y)


def test_encoder_multi_image_input_channels():
    enc = ResnetEncoder(18, num_input_images=2)
    assert enc.conv1.in_channels == 6
    feats = enc(images(64, 64, n=2))
    assert tuple(feats[-1].shape) == (BATCH, 512, 2, 2)


# ------------------------------------------------------------------------------- weight loading
def test_encoder_loads_local_torchvision_state_dict(tmp_path):
    ref = models.resnet18(weights=None)
    with torch.no_grad():
        ref.layer4[1].bn2.running_mean.uniform_(-1, 1)  # a buffer, not only parameters
    path = tmp_path / "resnet18.pth"
    torch.save(ref.state_dict(), path)

    enc = ResnetEncoder(18, weights_path=str(path))
    assert torch.equal(enc.conv1.weight, ref.conv1.weight)
    assert torch.equal(enc.layer3[0].downsample[0].weight, ref.layer3[0].downsample[0].weight)
    assert torch.equal(enc.layer4[1].bn2.running_mean, ref.layer4[1].bn2.running_mean)
    assert not torch.equal(ResnetEncoder(18).conv1.weight, ref.conv1.weight)  # not a coincidence

    # A stack of identical images through the 2-image encoder gives the 1-image response:
    # conv1 is repeated over the inputs and divided by their number.
    enc2 = ResnetEncoder(18, num_input_images=2, weights_path=path).eval()
    torch.testing.assert_close(enc2.conv1.weight, torch.cat([ref.conv1.weight] * 2, dim=1) / 2)
    x = images(64, 64)
    with torch.no_grad():
        torch.testing.assert_close(enc2(torch.cat([x, x], 1))[-1], enc.eval()(x)[-1], rtol=1e-4, atol=1e-5)


def test_encoder_loads_state_dict_without_bn_counters(tmp_path):
    # The original model-zoo files predate BatchNorm's num_batches_tracked buffers.
    state = {k: v for k, v in models.resnet18(weights=None).state_dict().items() if "num_batches" not in k}
    torch.save(state, tmp_path / "old.pth")
    enc = ResnetEncoder(18, weights_path=tmp_path / "old.pth")
    assert torch.equal(enc.bn1.weight, state["bn1.weight"])


def test_encoder_weights_missing_file_names_path(tmp_path):
    path = tmp_path / "nope" / "resnet18.pth"
    with pytest.raises(FileNotFoundError, match="resnet18.pth"):
        ResnetEncoder(18, weights_path=str(path))


def test_encoder_weights_incompatible_keys_are_named(tmp_path):
    torch.save(models.resnet34(weights=None).state_dict(), tmp_path / "r34.pth")
    with pytest.raises(ValueError, match=r"unexpected keys \[layer1\.2\."):
        ResnetEncoder(18, weights_path=tmp_path / "r34.pth")
    torch.save(models.resnet18(weights=None).state_dict(), tmp_path / "r18.pth")
    with pytest.raises(ValueError, match=r"missing keys \[layer1\.2\."):
        ResnetEncoder(34, weights_path=tmp_path / "r18.pth")
    state = models.resnet18(weights=None).state_dict()
    state["layer2.0.conv1.weight"] = torch.zeros(128, 64, 1, 1)
    torch.save(state, tmp_path / "bad_shape.pth")
    with pytest.raises(ValueError, match=r"mis-shaped keys \[layer2\.0\.conv1\.weight"):
        ResnetEncoder(18, weights_path=tmp_path / "bad_shape.pth")
    torch.save(torch.zeros(3), tmp_path / "tensor.pth")
    with pytest.raises(ValueError, match="weights_path: expected a ResNet state_dict"):
        ResnetEncoder(18, weights_path=tmp_path / "tensor.pth")


# ---------------------------------------------------------------------------------------- depth
@pytest.mark.parametrize("hw", SIZES)
def test_depth_decoder_shapes_and_range(hw):
    h, w = hw
    enc = ResnetEncoder(18)
    dec = DepthDecoder(enc.num_ch_enc)
    out = dec(enc(images(h, w)))
    assert sorted(out) == [0, 1, 2, 3]
    for s, disp in out.items():
        assert tuple(disp.shape) == (BATCH, 1, h // 2**s, w // 2**s)
        assert bool(((disp > 0) & (disp < 1)).all())


def test_depth_decoder_options():
    enc = ResnetEncoder(18)
    feats = enc(images(64, 64))
    out = DepthDecoder(enc.num_ch_enc, scales=(0, 4), num_output_channels=2, use_skips=False)(feats)
    assert sorted(out) == [0, 4]
    assert tuple(out[0].shape) == (BATCH, 2, 64, 64)
    assert tuple(out[4].shape) == (BATCH, 2, 4, 4)


def test_depth_decoder_uses_skips():
    enc = ResnetEncoder(18)
    feats = enc(images(64, 64))
    dec = DepthDecoder(enc.num_ch_enc, scales=(0,))
    changed = [f.clone() for f in feats]
    changed[0] = changed[0] + 1.0  # only the finest skip
    assert not torch.allclose(dec(feats)[0], dec(changed)[0])


def test_disp_to_depth_range_and_round_trip():
    disp = torch.rand(2, 1, 8, 8)
    scaled, depth = disp_to_depth(disp, 0.1, 20.0)
    torch.testing.assert_close(scaled, 1.0 / depth)
    assert bool(((depth >= 0.1 - 1e-6) & (depth <= 20.0 + 1e-4)).all())
    ends = disp_to_depth(torch.tensor([0.0, 1.0]), 0.1, 100.0)[1]
    torch.testing.assert_close(ends, torch.tensor([100.0, 0.1]))
    torch.testing.assert_close(depth_to_disp(depth, 0.1, 20.0), disp, rtol=1e-5, atol=1e-5)
    d = torch.linspace(0.1, 80.0, 50, dtype=torch.float64)
    torch.testing.assert_close(disp_to_depth(depth_to_disp(d, 0.1, 80.0), 0.1, 80.0)[1], d)


@pytest.mark.parametrize("lo, hi", [(0.0, 10.0), (5.0, 1.0), (-1.0, 10.0)])
def test_disp_to_depth_bad_range(lo, hi):
    with pytest.raises(ValueError, match="min_depth, max_depth"):
        disp_to_depth(torch.rand(3), lo, hi)
    with pytest.raises(ValueError, match="min_depth, max_depth"):
        depth_to_disp(torch.rand(3) + 1, lo, hi)


# ----------------------------------------------------------------------------------------- pose
@pytest.mark.parametrize("hw", SIZES)
def test_pose_net_shapes_and_order_dependence(hw):
    net = PoseNet(18).eval()
    a, b = images(*hw), images(*hw)
    with torch.no_grad():
        rot_ab, t_ab = net(a, b)
        rot_ba, t_ba = net(b, a)
    assert tuple(rot_ab.shape) == (BATCH, 3) and tuple(t_ab.shape) == (BATCH, 3)
    assert not torch.allclose(rot_ab, rot_ba, rtol=0, atol=1e-7)
    assert not torch.allclose(t_ab, t_ba, rtol=0, atol=1e-7)
    # The 0.01 output scale keeps the initial motion near identity.
    assert float(torch.cat([rot_ab, t_ab]).abs().max()) < 0.05


def test_pose_decoder_multi_frame_multi_input():
    enc = ResnetEncoder(18)
    fa, fb = enc(images(64, 64)), enc(images(64, 64))
    dec = PoseDecoder(enc.num_ch_enc, num_input_features=2, num_frames_to_predict_for=3)
    rot, t = dec([fa, fb])
    assert tuple(rot.shape) == (BATCH, 3, 1, 3) and tuple(t.shape) == (BATCH, 3, 1, 3)
    single = PoseDecoder(enc.num_ch_enc)
    rot1, _ = single(fa)  # one encoder output may be passed as is
    rot2, _ = single([fa])
    assert tuple(rot1.shape) == (BATCH, 1, 1, 3)
    torch.testing.assert_close(rot1, rot2)


def test_pose_net_gradients_reach_all_parameters():
    net = PoseNet(18)
    rot, t = net(images(64, 64), images(64, 64))
    (rot.square().sum() + t.square().sum()).backward()
    assert_all_grads(net)


# --------------------------------------------------------------------------------- camera head
@pytest.mark.parametrize("hw", SIZES)
def test_camera_head_shapes_range_and_valid_camera(hw):
    enc = ResnetEncoder(18)
    head = CameraHead.for_image_size(hw, n_segments=N_B)
    assert head.feature_size == (hw[0] // 32, hw[1] // 32)
    feats = enc(images(*hw))
    params = head(feats)
    assert tuple(params.shape) == (BATCH, 2 * N_B + 4)
    assert bool(((params > 0) & (params < 1)).all())
    torch.testing.assert_close(head(feats[-1]), params)  # the last map alone works too
    cam = AxisymmetricCamera.from_network(params)
    assert cam.num_segments == N_B and cam.batch_size == BATCH
    # Re-building with validation checks every structural constraint of the model.
    AxisymmetricCamera(cam.b, cam.h, cam.r, cam.o, validate=True)
    rays, valid = cam.rays(*hw)
    assert bool(torch.isfinite(rays).all()) and bool(valid.any())


def test_camera_head_feature_size_from_image_size():
    assert CameraHead.for_image_size((128, 256)).feature_size == (4, 8)
    assert CameraHead.for_image_size((192, 640)).feature_size == (6, 20)
    assert CameraHead.for_image_size((100, 70)).feature_size == (4, 3)  # ceil, as the ResNet strides
    # 6x20 -> 3x10 -> 2x5 -> 1x3 after the three stride-2 convs.
    assert CameraHead.for_image_size((192, 640)).flat_features == 512 * 1 * 3
    assert CameraHead(2048, (2, 2), conv_channels=64).flat_features == 64
    # The flattened size follows the resolution (a pooled head would not).
    enc = ResnetEncoder(18)
    x = images(192, 640, batch=1)
    assert tuple(CameraHead.for_image_size((192, 640))(enc(x)).shape) == (1, 2 * N_B + 4)


def test_camera_head_initial_camera_is_mid_range():
    enc = ResnetEncoder(18)
    hw = (64, 128)
    with torch.no_grad():
        params = CameraHead.for_image_size(hw)(enc(images(*hw)))
    assert float((params - 0.5).abs().max()) < 0.05
    # The last layer starts small (std 1e-3, bias 0): PyTorch's default init would already be
    # 0.02 away from 0.5 on these features.
    assert float((params - 0.5).abs().max()) < 2e-3
    cam = AxisymmetricCamera.from_network(params)
    mid = AxisymmetricCamera.from_network(torch.full_like(params, 0.5))
    torch.testing.assert_close(cam.r, torch.ones(BATCH, 2), atol=0.1, rtol=0)
    torch.testing.assert_close(cam.o, torch.zeros(BATCH, 2), atol=0.1, rtol=0)
    w = torch.linspace(0.0, 1.0, 21).expand(BATCH, -1)
    angle_error = (cam.ray_angle(w) - mid.ray_angle(w)).abs().max()
    assert float(angle_error) < math.radians(5.0)
    # The mid-range camera is about an equidistant 180-degree fisheye: rim at 90 degrees.
    torch.testing.assert_close(mid.ray_angle(w)[:, -1], torch.full((BATCH,), math.pi / 2))


def test_camera_head_gradients_reach_all_parameters():
    enc = ResnetEncoder(18)
    head = CameraHead.for_image_size((64, 64))
    params = head(enc(images(64, 64)))
    cam = AxisymmetricCamera.from_network(params)
    rays, valid = cam.rays(16, 16)
    (rays * valid).square().mean().backward()
    assert_all_grads(head)
    assert_all_grads(enc)


def test_depth_decoder_gradients_reach_all_parameters():
    enc = ResnetEncoder(18)
    dec = DepthDecoder(enc.num_ch_enc)
    out = dec(enc(images(64, 64)))
    sum(d.mean() for d in out.values()).backward()
    assert_all_grads(dec)
    assert_all_grads(enc)


def test_flip_params_is_an_involution_on_o_x_only():
    params = torch.rand(3, 2 * N_B + 4)
    flipped = flip_params(params)
    torch.testing.assert_close(flip_params(flipped), params)
    torch.testing.assert_close(flipped[:, -2], 1.0 - params[:, -2])
    torch.testing.assert_close(flipped[:, :-2], params[:, :-2])
    torch.testing.assert_close(flipped[:, -1], params[:, -1])
    o = AxisymmetricCamera.from_network(params).o
    o_flipped = AxisymmetricCamera.from_network(flipped).o
    torch.testing.assert_close(o_flipped, torch.stack([-o[:, 0], o[:, 1]], dim=1))


def _spread_head(hw):
    head = CameraHead.for_image_size(hw)
    # Outputs far from 0.5, so that an unflipped o_x could not pass for 0.5 by accident.
    with torch.no_grad():
        head.fc[-1].weight.normal_(std=0.5)
        head.fc[-1].bias.normal_(std=1.0)
    return head


def test_flip_averaged_symmetric_image_has_centred_axis():
    hw = (64, 128)
    enc, head = ResnetEncoder(18).eval(), _spread_head(hw)
    x = images(*hw)
    x = 0.5 * (x + x.flip(-1))  # horizontally symmetric
    with torch.no_grad():
        f, f_flip = enc(x), enc(x.flip(-1))
        plain = head(f)
        averaged = head.forward_flip_averaged(f, f_flip)
    assert float((plain[:, -2] - 0.5).abs().min()) > 1e-3  # the test is not vacuous
    torch.testing.assert_close(averaged[:, -2], torch.full((BATCH,), 0.5), rtol=0, atol=1e-6)
    torch.testing.assert_close(averaged[:, :-2], plain[:, :-2])
    torch.testing.assert_close(averaged[:, -1], plain[:, -1])


def test_flip_averaged_is_flip_equivariant():
    hw = (64, 64)
    enc, head = ResnetEncoder(18).eval(), _spread_head(hw)
    x = images(*hw)
    with torch.no_grad():
        f, f_flip = enc(x), enc(x.flip(-1))
        p = head.forward_flip_averaged(f, f_flip)
        p_of_flip = head.forward_flip_averaged(f_flip, f)
        expected = 0.5 * (head(f) + flip_params(head(f_flip)))
    torch.testing.assert_close(p, expected)
    torch.testing.assert_close(flip_params(p_of_flip), p)
    assert bool(((p > 0) & (p < 1)).all())


# ------------------------------------------------------------------------------------ bad input
def test_encoder_bad_images_raise():
    enc = ResnetEncoder(18, num_input_images=2)
    for bad in (images(64, 64), images(64, 48, n=2), torch.rand(6, 64, 64), images(0, 64, n=2)):
        with pytest.raises(ValueError, match=r"images: expected shape \(B, 6, H, W\) with H, W"):
            enc(bad)
    with pytest.raises(ValueError, match="images: expected a torch.Tensor"):
        enc([1, 2, 3])
    with pytest.raises(ValueError, match="num_layers"):
        ResnetEncoder(20)
    with pytest.raises(ValueError, match="num_input_images"):
        ResnetEncoder(18, num_input_images=0)


def test_depth_decoder_bad_features_raise():
    enc = ResnetEncoder(18)
    feats = enc(images(64, 64))
    dec = DepthDecoder(enc.num_ch_enc)
    wrong_channels = feats[:4] + [torch.rand(BATCH, 256, 2, 2)]
    wrong_size = feats[:4] + [torch.rand(BATCH, 512, 4, 4)]
    wrong_batch = feats[:4] + [torch.rand(1, 512, 2, 2)]
    for bad in (feats[:4], wrong_channels, wrong_size, wrong_batch, feats[-1]):
        with pytest.raises(ValueError, match=r"features: expected 5 encoder maps \[\(B, 64, H/2, W/2\)"):
            dec(bad)
    with pytest.raises(ValueError, match="scales"):
        DepthDecoder(enc.num_ch_enc, scales=(0, 5))
    with pytest.raises(ValueError, match="num_ch_enc"):
        DepthDecoder([64, 64, 128])


def test_pose_bad_inputs_raise():
    net = PoseNet(18)
    with pytest.raises(ValueError, match="image_b: expected shape"):
        net(images(64, 64), images(64, 128))
    with pytest.raises(ValueError, match="image_a: expected shape"):
        net(images(64, 64, n=2), images(64, 64, n=2))
    with pytest.raises(ValueError, match=r"image_a: expected shape \(B, 3, H, W\) with H, W"):
        net(images(64, 40), images(64, 40))
    dec = PoseDecoder([64, 64, 128, 256, 512], num_input_features=2)
    feats = ResnetEncoder(18)(images(64, 64))
    with pytest.raises(ValueError, match="features: expected 2 encoder output"):
        dec([feats])
    with pytest.raises(ValueError, match=r"features: expected 2 encoder output.*\(B, 512, h, w\)"):
        dec([feats, feats[:3]])


def test_camera_head_bad_inputs_raise():
    head = CameraHead.for_image_size((64, 64))
    feats = ResnetEncoder(18)(images(64, 128))
    with pytest.raises(
        ValueError, match=r"features: expected the last encoder map of shape \(B, 512, 2, 2\)"
    ):
        head(feats)
    with pytest.raises(ValueError, match=r"features: expected the last encoder map"):
        head(torch.rand(BATCH, 512, 2))
    with pytest.raises(ValueError, match=r"features: expected the last encoder map"):
        head.forward_flip_averaged(torch.rand(BATCH, 512, 2, 2), feats)
    with pytest.raises(ValueError, match="feature_size: required"):
        CameraHead(512)
    with pytest.raises(ValueError, match="feature_size: expected two positive integers"):
        CameraHead(512, (0, 2))
    with pytest.raises(ValueError, match="image_hw"):
        CameraHead.for_image_size((64,))
    for bad in (torch.rand(2, 5), torch.rand(2, 7), torch.rand(68)):
        with pytest.raises(ValueError, match="params: expected"):
            flip_params(bad)


# ---------------------------------------------------------------------------------------- layers
def test_elu_from_exp_is_torchs_elu_in_values_and_gradients():
    """The decoder's ELU (exp(x) - 1 instead of expm1 on CPU): torch's ELU in float64 to 1e-15,
    its gradient too (a custom backward), and to float rounding in float32; with and without grad,
    in place or not."""
    x = torch.linspace(-20, 20, 4001, dtype=torch.float64).view(1, 1, 1, -1).requires_grad_(True)
    y = elu(x)
    ref = torch.nn.functional.elu(x)
    torch.testing.assert_close(y, ref, rtol=0, atol=1e-15)
    g = torch.randn_like(x)
    (grad,) = torch.autograd.grad(y, x, g)
    (grad_ref,) = torch.autograd.grad(ref, x, g)
    torch.testing.assert_close(grad, grad_ref, rtol=0, atol=1e-15)
    assert torch.autograd.gradcheck(elu, (torch.randn(2, 3, dtype=torch.float64, requires_grad=True),))
    with torch.no_grad():
        torch.testing.assert_close(elu(x), ref, rtol=0, atol=1e-15)
    z = x * 1.0  # in place on a non-leaf, as the decoder's ConvBlock does
    y_inplace = elu(z, inplace=True)
    assert y_inplace.data_ptr() == z.data_ptr()
    (grad_inplace,) = torch.autograd.grad(y_inplace, x, g)
    torch.testing.assert_close(grad_inplace, grad_ref, rtol=0, atol=1e-15)
    x32 = torch.randn(2, 4, 8, 8) * 3
    torch.testing.assert_close(elu(x32), torch.nn.functional.elu(x32), rtol=1e-6, atol=2e-7)


@pytest.mark.parametrize("skip, upsample", [(False, False), (False, True), (True, True)])
def test_conv3x3_rebuilding_its_input_in_backward_changes_no_gradient(skip, upsample):
    """Training on CPU, Conv3x3 keeps its input's parts (the map before upsampling, the skip map)
    instead of the padded input and rebuilds that in backward: output and every gradient are the
    plain pad-then-convolve module's (float64), and nothing of the padded input's size is kept."""
    torch.manual_seed(0)
    conv = Conv3x3(4 + (3 if skip else 0), 5).double()
    x = torch.randn(2, 4, 6, 10, dtype=torch.float64, requires_grad=True)
    s = torch.randn(2, 3, 12, 20, dtype=torch.float64, requires_grad=True) if skip else None
    if not upsample and skip:
        s = s[:, :, :6, :10]
    kept = []
    with torch.autograd.graph.saved_tensors_hooks(lambda t: kept.append(t.shape) or t, lambda t: t):
        y = conv(x, s, upsample)
    inputs = [x] + ([s] if skip else []) + list(conv.parameters())
    g = torch.randn_like(y)
    grads = torch.autograd.grad(y, inputs, g)
    h, w = (12, 20) if upsample else (6, 10)
    assert kept and all(tuple(k[-2:]) != (h + 2, w + 2) for k in kept), kept
    ref_in = torch.nn.functional.interpolate(x, scale_factor=2, mode="nearest") if upsample else x
    ref_in = torch.cat([ref_in, s], 1) if skip else ref_in
    ref = conv.conv(torch.nn.functional.pad(ref_in, (1, 1, 1, 1), mode="reflect"))
    torch.testing.assert_close(y, ref, rtol=0, atol=1e-12)
    for got, want in zip(grads, torch.autograd.grad(ref, inputs, g)):
        torch.testing.assert_close(got, want, rtol=0, atol=1e-12)
    with torch.no_grad():  # inference: the plain path
        torch.testing.assert_close(conv(x, s, upsample), ref, rtol=0, atol=1e-12)
