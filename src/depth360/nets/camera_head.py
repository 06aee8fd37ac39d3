"""Camera network f_cam (paper eq. cam_net): encoder features -> axisymmetric camera parameters.

Structure (docs/design.md §3, from the first author's later public release): three stride-2 3x3 convs with
ReLU on the last encoder feature map, flattened, Linear -> 256, ReLU, Linear -> ``2 N_b + 4``,
sigmoid. The outputs are the layout :meth:`AxisymmetricCamera.from_network` consumes::

    [N_b segment widths, N_b slope increments, r_x, r_y, o_x, o_y]     all in (0, 1)

The flattened size depends on the input resolution, so a head serves one image size.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from depth360.nets.encoder import ENCODER_STRIDE
from depth360.utils.checks import check_shape, check_tensor

_NUM_CONVS = 3
# Small enough that the initial outputs sit at sigmoid(~0) = 0.5, the "mid-range" camera of
# from_network (uniform segments, about an equidistant 180-degree lens, r = 1, o = 0), yet not
# zero, so the gradient reaches the layers below from the first step.
_LAST_LAYER_STD = 1e-3


def _ceil_div(a: int, b: int) -> int:
    return -(-a // b)


def _conv_out(size: int) -> int:
    # A 3x3, stride-2, padding-1 conv maps n -> ceil(n / 2).
    return _ceil_div(size, 2)


class CameraHead(nn.Module):
    """Last encoder feature map ``(B, C, h, w)`` -> camera parameters ``(B, 2 N_b + 4)`` in (0, 1).

    Args:
        in_channels: channels of the last encoder map (512 for ResNet-18/34, 2048 for ResNet-50).
        feature_size: ``(h, w)`` of that map (image size / 32); required. See :meth:`for_image_size`.
        n_segments: ``N_b``, segments of the projection surface.
        hidden: width of the hidden fully connected layer.
        conv_channels: channels of the three convs.
    """

    def __init__(
        self,
        in_channels: int = 512,
        feature_size: tuple[int, int] | None = None,
        n_segments: int = 32,
        hidden: int = 256,
        conv_channels: int = 512,
    ) -> None:
        super().__init__()
        if feature_size is None:
            raise ValueError("feature_size: required, the (h, w) of the last encoder feature map")
        if len(feature_size) != 2 or not all(int(s) == s and s >= 1 for s in feature_size):
            raise ValueError(f"feature_size: expected two positive integers (h, w), got {feature_size}")
        for name, v in (("in_channels", in_channels), ("n_segments", n_segments), ("hidden", hidden)):
            if v < 1:
                raise ValueError(f"{name}: expected >= 1, got {v}")
        if conv_channels < 1:
            raise ValueError(f"conv_channels: expected >= 1, got {conv_channels}")
        self.in_channels = in_channels
        self.feature_size = (int(feature_size[0]), int(feature_size[1]))
        self.n_segments = n_segments
        self.num_outputs = 2 * n_segments + 4

        layers: list[nn.Module] = []
        c = in_channels
        for _ in range(_NUM_CONVS):
            layers += [nn.Conv2d(c, conv_channels, kernel_size=3, stride=2, padding=1), nn.ReLU()]
            c = conv_channels
        self.convs = nn.Sequential(*layers)
        h, w = self.feature_size
        for _ in range(_NUM_CONVS):
            h, w = _conv_out(h), _conv_out(w)
        self.flat_features = conv_channels * h * w
        self.fc = nn.Sequential(
            nn.Linear(self.flat_features, hidden), nn.ReLU(), nn.Linear(hidden, self.num_outputs)
        )
        last = self.fc[-1]
        nn.init.normal_(last.weight, std=_LAST_LAYER_STD)
        nn.init.zeros_(last.bias)

    @classmethod
    def for_image_size(
        cls,
        image_hw: tuple[int, int],
        n_segments: int = 32,
        in_channels: int = 512,
        hidden: int = 256,
        conv_channels: int = 512,
    ) -> CameraHead:
        """A head for images of ``image_hw = (H, W)`` (last ResNet map: ``ceil(H/32) x ceil(W/32)``)."""
        if len(image_hw) != 2 or not all(int(s) == s and s >= 1 for s in image_hw):
            raise ValueError(f"image_hw: expected two positive integers (H, W), got {image_hw}")
        # Every stride-2 stage of the ResNet maps n -> ceil(n / 2); five of them make ceil(n / 32).
        feature_size = (
            _ceil_div(int(image_hw[0]), ENCODER_STRIDE),
            _ceil_div(int(image_hw[1]), ENCODER_STRIDE),
        )
        return cls(in_channels, feature_size, n_segments, hidden, conv_channels)

    def forward(self, features: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
        """``features``: the last encoder map ``(B, C, h, w)`` or the encoder's list of maps (its
        last is used) -> ``(B, 2 N_b + 4)`` in (0, 1)."""
        x = self._last_map(features)
        return torch.sigmoid(self.fc(torch.flatten(self.convs(x), 1)))

    def forward_flip_averaged(
        self,
        features: torch.Tensor | Sequence[torch.Tensor],
        features_of_flipped_image: torch.Tensor | Sequence[torch.Tensor],
    ) -> torch.Tensor:
        """Mean of the prediction for an image and the flip-corrected prediction for its horizontal
        flip (inference-time averaging of the public release): ``(B, 2 N_b + 4)`` in (0, 1).

        A horizontally symmetric image therefore gets ``o_x = 0`` (output 0.5) exactly.
        """
        params = self.forward(features)
        params_flipped = self.forward(features_of_flipped_image)
        return 0.5 * (params + flip_params(params_flipped))

    def _last_map(self, features: object) -> torch.Tensor:
        if not isinstance(features, torch.Tensor) and isinstance(features, Sequence) and features:
            features = features[-1]
        x = check_tensor("features", features)
        h, w = self.feature_size
        if x.dim() != 4 or tuple(x.shape[1:]) != (self.in_channels, h, w):
            raise ValueError(
                f"features: expected the last encoder map of shape (B, {self.in_channels}, {h}, {w}) "
                f"(the head was built for feature_size {self.feature_size}, images of about "
                f"{h * ENCODER_STRIDE}x{w * ENCODER_STRIDE}), got {tuple(x.shape)}"
            )
        return x


def flip_params(params: torch.Tensor) -> torch.Tensor:
    """Camera parameters ``(B, 2 N_b + 4)`` of an image -> those of its horizontal flip.

    Mirroring ``u -> -u`` maps ``x = u / r_x + o_x`` to ``-x``, i.e. ``o_x -> -o_x``, which in
    sigmoid space (``o = o_range (2 s - 1)``) is ``s_ox -> 1 - s_ox``; the surface is axisymmetric
    and ``r`` unchanged. The rule is per lens image; mirroring a whole front | back image also swaps
    the lenses' places, which is the caller's bookkeeping. An involution: applying it twice is the
    identity.
    """
    dims = check_shape("params", params, ("B", "P"))
    if dims["P"] < 6 or (dims["P"] - 4) % 2:
        raise ValueError(f"params: expected (B, 2 N + 4) with N >= 1, got {tuple(params.shape)}")
    o_x = params[:, -2:-1]
    return torch.cat([params[:, :-2], 1.0 - o_x, params[:, -1:]], dim=1)
