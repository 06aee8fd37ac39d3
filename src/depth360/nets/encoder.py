"""ResNet encoder of the depth and pose networks (monodepth2's structure, paper §IV)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import torch
from torch import nn
from torchvision import models

from depth360.utils.checks import check_tensor

_RESNETS = {18: models.resnet18, 34: models.resnet34, 50: models.resnet50}
_STEM_CHANNELS = 64
#: Total stride of the last feature map; inputs must be multiples of it so that every decoder
#: upsampling lands exactly on the resolution of its skip connection.
ENCODER_STRIDE = 32

# monodepth2's input normalisation (one mean / std for all channels, not ImageNet's per-channel
# values): kept so that weights trained with monodepth2's recipe transfer unchanged.
_MEAN, _STD = 0.45, 0.225


class ResnetEncoder(nn.Module):
    """A torchvision ResNet cut before its pooling / classifier, returning 5 feature maps.

    Args:
        num_layers: 18, 34 or 50.
        num_input_images: images stacked along the channels (2 for the pose network); conv1
            takes ``3 * num_input_images`` channels.
        weights_path: optional local torchvision-format ResNet ``state_dict`` (``.pth``), e.g.
            ImageNet weights downloaded beforehand. The network is never downloaded; without a
            file it is randomly initialised. A 3-channel conv1 is repeated over the stacked images
            and divided by their number (so a stack of identical images gives the pretrained
            response); the classifier (``fc.*``) is ignored.
        channels_last: run the convolutions on channels-last (NHWC) tensors. Same values; on CPU
            oneDNN's NHWC kernels are faster for these layers (docs/performance.md), and on GPU it is
            the layout tensor cores prefer. The feature maps are returned in that layout.

    Attributes:
        num_ch_enc: channels of the 5 feature maps, ``[64, 64, 128, 256, 512]`` for ResNet-18/34
            and ``[64, 256, 512, 1024, 2048]`` for ResNet-50.

    Its ``state_dict`` keys are torchvision's (``conv1.weight``, ``layer1.0.conv1.weight``, ...)
    without ``fc``.
    """

    def __init__(
        self,
        num_layers: int = 18,
        num_input_images: int = 1,
        weights_path: str | os.PathLike | None = None,
        channels_last: bool = False,
    ) -> None:
        super().__init__()
        if num_layers not in _RESNETS:
            raise ValueError(f"num_layers: expected one of {sorted(_RESNETS)}, got {num_layers}")
        if num_input_images < 1:
            raise ValueError(f"num_input_images: expected >= 1, got {num_input_images}")
        self.num_layers = num_layers
        self.num_input_images = num_input_images
        self.channels_last = bool(channels_last)
        self.num_ch_enc = [64, 64, 128, 256, 512]
        if num_layers > 34:
            self.num_ch_enc[1:] = [4 * c for c in self.num_ch_enc[1:]]

        net = _RESNETS[num_layers](weights=None)
        if num_input_images > 1:
            net.conv1 = nn.Conv2d(
                3 * num_input_images, _STEM_CHANNELS, kernel_size=7, stride=2, padding=3, bias=False
            )
            # torchvision's own initialisation of conv1, so random init matches the 1-image case.
            nn.init.kaiming_normal_(net.conv1.weight, mode="fan_out", nonlinearity="relu")
        # Only the feature extractor is kept: an unused classifier would hold parameters that never
        # receive gradients.
        self.conv1, self.bn1, self.relu, self.maxpool = net.conv1, net.bn1, net.relu, net.maxpool
        self.layer1, self.layer2, self.layer3, self.layer4 = net.layer1, net.layer2, net.layer3, net.layer4

        if weights_path is not None:
            self.load_torchvision_weights(weights_path)

    @property
    def in_channels(self) -> int:
        return 3 * self.num_input_images

    def load_torchvision_weights(self, weights_path: str | os.PathLike) -> None:
        """Load a local torchvision-format ResNet ``state_dict``.

        Raises:
            FileNotFoundError: no file at ``weights_path``.
            ValueError: the file is not a ``state_dict`` of this ResNet (missing, unexpected or
                mis-shaped keys are named).
        """
        path = Path(weights_path)
        if not path.is_file():
            raise FileNotFoundError(f"weights_path: no such file: {str(path)!r}")
        try:
            state = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # unpickling errors come in many types; report them as bad input
            raise ValueError(f"weights_path: could not read a state_dict from {str(path)!r}: {e}") from e
        if not isinstance(state, Mapping):
            raise ValueError(
                f"weights_path: expected a ResNet state_dict in {str(path)!r}, got {type(state).__name__}"
            )
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        conv1 = state.get("conv1.weight")
        if isinstance(conv1, torch.Tensor) and conv1.dim() == 4 and conv1.shape[1] == 3 < self.in_channels:
            state["conv1.weight"] = conv1.repeat(1, self.num_input_images, 1, 1) / self.num_input_images

        own = self.state_dict()
        # Files saved before PyTorch 0.4.1 (e.g. the original model-zoo ResNets) lack the BN
        # counters; BatchNorm fills them in on load.
        missing = sorted(k for k in own if k not in state and not k.endswith("num_batches_tracked"))
        unexpected = sorted(k for k in state if k not in own)
        mis_shaped = sorted(
            f"{k} {tuple(v.shape)} != {tuple(own[k].shape)}"
            for k, v in state.items()
            if k in own and (not isinstance(v, torch.Tensor) or v.shape != own[k].shape)
        )
        problems = [
            f"{what} keys {_preview(keys)}"
            for what, keys in (("missing", missing), ("unexpected", unexpected), ("mis-shaped", mis_shaped))
            if keys
        ]
        if problems:
            raise ValueError(
                f"weights_path: {str(path)!r} is not a ResNet-{self.num_layers} state_dict "
                f"({self.in_channels} input channels): " + "; ".join(problems)
            )
        self.load_state_dict(state, strict=True)

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        """``images (B, 3 n, H, W)`` in [0, 1], H and W multiples of 32 -> 5 feature maps.

        Returns:
            ``[(B, c_0, H/2, W/2), (B, c_1, H/4, W/4), ..., (B, c_4, H/32, W/32)]`` with
            ``c = num_ch_enc``.
        """
        self._check_images(images)
        if self.channels_last:
            images = images.contiguous(memory_format=torch.channels_last)
        x = (images - _MEAN) / _STD
        f0 = self.relu(self.bn1(self.conv1(x)))
        f1 = self.layer1(self.maxpool(f0))
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f0, f1, f2, f3, f4]

    def _check_images(self, images: object) -> None:
        images = check_tensor("images", images)
        ok = (
            images.dim() == 4
            and images.shape[1] == self.in_channels
            and images.shape[2] % ENCODER_STRIDE == 0
            and images.shape[3] % ENCODER_STRIDE == 0
            and images.shape[2] > 0
            and images.shape[3] > 0
        )
        if not ok:
            raise ValueError(
                f"images: expected shape (B, {self.in_channels}, H, W) with H, W positive multiples of "
                f"{ENCODER_STRIDE}, got {tuple(images.shape)}"
            )


def _preview(keys: list[str], limit: int = 5) -> str:
    shown = ", ".join(keys[:limit])
    return f"[{shown}{f', ... ({len(keys)} in all)' if len(keys) > limit else ''}]"
