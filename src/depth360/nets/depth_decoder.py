"""Depth decoder (monodepth2's structure, paper §IV) and the disparity <-> depth maps."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from depth360.nets.layers import Conv3x3, ConvBlock

#: Decoder channels at the 5 levels, finest (stride 1) first.
NUM_CH_DEC = (16, 32, 64, 128, 256)
_NUM_LEVELS = 5


class DepthDecoder(nn.Module):
    """U-Net decoder from the 5 encoder feature maps to multi-scale sigmoid "disparities".

    Level ``i = 4..0``: ConvBlock to ``NUM_CH_DEC[i]`` channels, nearest 2x upsampling, concat the
    skip ``features[i - 1]`` (none at ``i = 0``), ConvBlock; at the requested scales a 3x3 conv +
    sigmoid head reads out the disparity.

    Args:
        num_ch_enc: channels of the 5 encoder feature maps (``ResnetEncoder.num_ch_enc``).
        scales: output scales ``s`` (``0`` = input resolution).
        num_output_channels: channels of each output.
        use_skips: concatenate the encoder skip connections.
        channels_last: run the convolutions on channels-last (NHWC) tensors (see
            :class:`~depth360.nets.encoder.ResnetEncoder`); the outputs are returned contiguous.
    """

    def __init__(
        self,
        num_ch_enc: Sequence[int],
        scales: Sequence[int] = (0, 1, 2, 3),
        num_output_channels: int = 1,
        use_skips: bool = True,
        channels_last: bool = False,
    ) -> None:
        super().__init__()
        if len(num_ch_enc) != _NUM_LEVELS:
            raise ValueError(f"num_ch_enc: expected {_NUM_LEVELS} channel counts, got {list(num_ch_enc)}")
        bad = [s for s in scales if not 0 <= s < _NUM_LEVELS]
        if bad or not scales:
            raise ValueError(
                f"scales: expected a non-empty subset of 0..{_NUM_LEVELS - 1}, got {list(scales)}"
            )
        if num_output_channels < 1:
            raise ValueError(f"num_output_channels: expected >= 1, got {num_output_channels}")
        self.num_ch_enc = [int(c) for c in num_ch_enc]
        self.scales = tuple(sorted(set(int(s) for s in scales)))
        self.num_output_channels = num_output_channels
        self.use_skips = use_skips
        self.channels_last = bool(channels_last)

        self.upconv_in = nn.ModuleList()  # before upsampling
        self.upconv_out = nn.ModuleList()  # after upsampling and the skip concat
        for i in range(_NUM_LEVELS):
            c_in = self.num_ch_enc[-1] if i == _NUM_LEVELS - 1 else NUM_CH_DEC[i + 1]
            self.upconv_in.append(ConvBlock(c_in, NUM_CH_DEC[i]))
            c_skip = self.num_ch_enc[i - 1] if use_skips and i > 0 else 0
            self.upconv_out.append(ConvBlock(NUM_CH_DEC[i] + c_skip, NUM_CH_DEC[i]))
        # ModuleDict keys must be strings.
        self.dispconv = nn.ModuleDict(
            {str(s): Conv3x3(NUM_CH_DEC[s], num_output_channels) for s in self.scales}
        )

    def forward(self, features: Sequence[torch.Tensor]) -> dict[int, torch.Tensor]:
        """5 encoder maps ``(B, c_i, H / 2^(i+1), W / 2^(i+1))`` -> ``{s: (B, C_out, H / 2^s, W / 2^s)}``.

        Outputs are in (0, 1) (sigmoid); map them to depth with :func:`disp_to_depth`.
        """
        self._check_features(features)
        if self.channels_last:
            features = [f.contiguous(memory_format=torch.channels_last) for f in features]
        outputs: dict[int, torch.Tensor] = {}
        x = features[-1]
        for i in range(_NUM_LEVELS - 1, -1, -1):
            skip = features[i - 1] if self.use_skips and i > 0 else None
            # upconv_out reads upsample2x(x) concatenated with the skip map.
            x = self.upconv_out[i](self.upconv_in[i](x), skip, upsample=True)
            if i in self.scales:
                outputs[i] = torch.sigmoid(self.dispconv[str(i)](x)).contiguous()
        return dict(sorted(outputs.items()))

    def init_output(self, disp: float) -> None:
        """Start every scale's output at the sigmoid value ``disp`` in (0, 1) (e.g. the disparity of
        the domain's median depth, :func:`depth_to_disp`): the readout biases become its logit and
        the readout weights are scaled down, so the first warps are at a plausible scale instead of
        monodepth2's sigmoid mid-point (about twice ``min_depth``)."""
        if not 0.0 < disp < 1.0:
            raise ValueError(f"disp: expected a sigmoid output in (0, 1), got {disp}")
        logit = float(torch.logit(torch.tensor(disp, dtype=torch.float64)))
        with torch.no_grad():
            for conv in self.dispconv.values():
                conv.conv.weight.mul_(0.1)
                conv.conv.bias.fill_(logit)

    def _check_features(self, features: object) -> None:
        expected = ", ".join(
            f"(B, {c}, H/{2 ** (i + 1)}, W/{2 ** (i + 1)})" for i, c in enumerate(self.num_ch_enc)
        )
        msg = f"features: expected {_NUM_LEVELS} encoder maps [{expected}]"
        if isinstance(features, torch.Tensor) or not isinstance(features, Sequence):
            raise ValueError(f"{msg}, got {type(features).__name__}")
        if len(features) != _NUM_LEVELS or not all(isinstance(f, torch.Tensor) for f in features):
            raise ValueError(f"{msg}, got a sequence of {len(features)} items")
        shapes = [tuple(f.shape) for f in features]
        if not all(len(s) == 4 for s in shapes):
            raise ValueError(f"{msg}, got shapes {shapes}")
        b, _, h, w = shapes[-1]
        ok = all(
            s[0] == b
            and s[1] == c
            and s[2] == h * 2 ** (_NUM_LEVELS - 1 - i)
            and s[3] == w * 2 ** (_NUM_LEVELS - 1 - i)
            for i, (s, c) in enumerate(zip(shapes, self.num_ch_enc))
        )
        if not ok:
            raise ValueError(f"{msg}, got shapes {shapes}")


def _depth_range(min_depth: float, max_depth: float) -> tuple[float, float]:
    if not 0 < min_depth < max_depth:
        raise ValueError(
            f"min_depth, max_depth: expected 0 < min_depth < max_depth, got {min_depth}, {max_depth}"
        )
    return 1.0 / max_depth, 1.0 / min_depth


def disp_to_depth(
    disp: torch.Tensor, min_depth: float, max_depth: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sigmoid output -> ``(scaled_disp, depth)``, same shape as ``disp``.

    ``disp`` in [0, 1] is mapped linearly onto ``[1 / max_depth, 1 / min_depth]`` (monodepth2), so
    depth lies in ``[min_depth, max_depth]``. Depth is Z along the optical axis (docs/design.md §2).
    """
    min_disp, max_disp = _depth_range(min_depth, max_depth)
    scaled_disp = min_disp + (max_disp - min_disp) * disp
    return scaled_disp, 1.0 / scaled_disp


def depth_to_disp(depth: torch.Tensor, min_depth: float, max_depth: float) -> torch.Tensor:
    """Inverse of :func:`disp_to_depth`: depth -> the sigmoid-space disparity (same shape).

    Depths inside ``[min_depth, max_depth]`` give values in [0, 1]; others fall outside it.
    """
    min_disp, max_disp = _depth_range(min_depth, max_depth)
    return (1.0 / depth - min_disp) / (max_disp - min_disp)
