"""Pose network: a ResNet on a stacked image pair and monodepth2's pose decoder (paper §IV)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from functools import partial

import torch
from torch import nn
from torch.utils.checkpoint import checkpoint

from depth360.nets.encoder import ENCODER_STRIDE, ResnetEncoder
from depth360.utils.checks import check_shape

_SQUEEZE_CHANNELS = 256
# Keeps the initial motion estimates near zero (identity pose), so that early training warps
# the source images only slightly (monodepth2's scaling).
_POSE_SCALE = 0.01


class PoseDecoder(nn.Module):
    """Last encoder feature map(s) -> axis-angle rotations and translations.

    1x1 squeeze conv (``num_ch_enc[-1] -> 256``) + ReLU per input, concat, two 3x3 convs (256) +
    ReLU, 1x1 conv to ``6 F``, spatial mean, times 0.01.

    Args:
        num_ch_enc: encoder channels (only the last is used).
        num_input_features: number of encoder outputs concatenated (1 for a stacked-pair encoder).
        num_frames_to_predict_for: ``F`` poses predicted at once.
        stride: stride of the two 3x3 convs.
    """

    def __init__(
        self,
        num_ch_enc: Sequence[int],
        num_input_features: int = 1,
        num_frames_to_predict_for: int = 1,
        stride: int = 1,
    ) -> None:
        super().__init__()
        if num_input_features < 1 or num_frames_to_predict_for < 1 or stride < 1:
            raise ValueError(
                "num_input_features, num_frames_to_predict_for, stride: expected >= 1, got "
                f"{num_input_features}, {num_frames_to_predict_for}, {stride}"
            )
        self.num_ch_enc = [int(c) for c in num_ch_enc]
        self.num_input_features = num_input_features
        self.num_frames = num_frames_to_predict_for
        self.squeeze = nn.Conv2d(self.num_ch_enc[-1], _SQUEEZE_CHANNELS, kernel_size=1)
        self.pose_convs = nn.ModuleList(
            [
                nn.Conv2d(
                    num_input_features * _SQUEEZE_CHANNELS, 256, kernel_size=3, stride=stride, padding=1
                ),
                nn.Conv2d(256, 256, kernel_size=3, stride=stride, padding=1),
                nn.Conv2d(256, 6 * num_frames_to_predict_for, kernel_size=1),
            ]
        )
        self.relu = nn.ReLU()

    def forward(
        self, features: Sequence[Sequence[torch.Tensor]] | Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Encoder outputs -> ``(axis_angle, translation)``, each ``(B, F, 1, 3)``.

        Args:
            features: ``num_input_features`` encoder outputs (lists of feature maps; only the last
                map ``(B, num_ch_enc[-1], h, w)`` of each is used). With one input, the encoder's
                list itself is accepted too.
        """
        if isinstance(features, Sequence) and features and isinstance(features[0], torch.Tensor):
            features = [features]  # a single encoder output
        last = self._last_maps(features)
        x = torch.cat([self.relu(self.squeeze(f)) for f in last], dim=1)
        for i, conv in enumerate(self.pose_convs):
            x = conv(x)
            if i < len(self.pose_convs) - 1:
                x = self.relu(x)
        out = _POSE_SCALE * x.mean(dim=(2, 3)).view(-1, self.num_frames, 1, 6)
        return out[..., :3], out[..., 3:]

    def _last_maps(self, features: object) -> list[torch.Tensor]:
        n, c = self.num_input_features, self.num_ch_enc[-1]
        msg = f"features: expected {n} encoder output(s), each ending in a (B, {c}, h, w) map"
        if isinstance(features, torch.Tensor) or not isinstance(features, Sequence) or len(features) != n:
            raise ValueError(f"{msg}, got {type(features).__name__}")
        last = []
        for f in features:
            if isinstance(f, torch.Tensor) or not isinstance(f, Sequence) or not f:
                raise ValueError(f"{msg}, got an item of type {type(f).__name__}")
            m = f[-1]
            if not isinstance(m, torch.Tensor) or m.dim() != 4 or m.shape[1] != c:
                got = tuple(m.shape) if isinstance(m, torch.Tensor) else type(m).__name__
                raise ValueError(f"{msg}, got {got}")
            last.append(m)
        if len({tuple(m.shape) for m in last}) > 1:
            raise ValueError(f"{msg} of one shape, got {[tuple(m.shape) for m in last]}")
        return last


class PoseNet(nn.Module):
    """A separate ResNet encoder on the stacked pair ``[image_a, image_b]`` + :class:`PoseDecoder`.

    Args:
        num_layers: ResNet depth (18, 34, 50).
        weights_path: optional local torchvision ResNet ``state_dict`` (see :class:`ResnetEncoder`).
        channels_last: the encoder's memory layout (see :class:`ResnetEncoder`).
        checkpoint: activation checkpointing when training (``torch.utils.checkpoint``, non-reentrant):
            keep only the input pair and recompute the activations in backward. The same outputs,
            gradients and batch-norm statistics (the recomputation does not update them a second time)
            for one more forward pass; at monodepth2's setting the two pairs' activations are 40 % of the
            step's saved tensors (docs/performance.md).
    """

    def __init__(
        self,
        num_layers: int = 18,
        weights_path: str | os.PathLike | None = None,
        channels_last: bool = False,
        checkpoint: bool = False,
    ) -> None:
        super().__init__()
        self.checkpoint = bool(checkpoint)
        self.encoder = ResnetEncoder(
            num_layers, num_input_images=2, weights_path=weights_path, channels_last=channels_last
        )
        self.decoder = PoseDecoder(self.encoder.num_ch_enc, num_input_features=1, num_frames_to_predict_for=1)

    def forward(self, image_a: torch.Tensor, image_b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``image_a, image_b (B, 3, H, W)`` -> ``(axis_angle (B, 3), translation (B, 3))``.

        The pair is ordered: swapping the images gives a different (ideally the inverse) motion.
        Which way the motion maps (a -> b or b -> a) is fixed by how the training loss uses it;
        ``depth360.geometry.pose_from_axis_angle`` builds the 4x4 transform.
        """
        dims = check_shape("image_a", image_a, ("B", 3, "H", "W"))
        check_shape("image_b", image_b, tuple(image_a.shape))
        if dims["H"] % ENCODER_STRIDE or dims["W"] % ENCODER_STRIDE or not dims["H"] or not dims["W"]:
            raise ValueError(
                f"image_a: expected shape (B, 3, H, W) with H, W positive multiples of {ENCODER_STRIDE}, "
                f"got {tuple(image_a.shape)}"
            )
        pair = torch.cat([image_a, image_b], dim=1)
        if self.checkpoint and self.training and torch.is_grad_enabled():
            contexts = (contextlib.nullcontext(), self._batch_norm_statistics_kept())
            return checkpoint(self._forward, pair, use_reentrant=False, context_fn=lambda: contexts)
        return self._forward(pair)

    def _forward(self, pair: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        axis_angle, translation = self.decoder(self.encoder(pair))
        return axis_angle[:, 0, 0], translation[:, 0, 0]

    @contextlib.contextmanager
    def _batch_norm_statistics_kept(self) -> Iterator[None]:
        """The recomputation in backward runs batch norm in training mode again, which would update
        its running statistics a second time from the same batch: they are put back afterwards."""
        buffers = list(self.buffers())
        saved = [b.clone() for b in buffers]
        try:
            yield
        finally:
            with torch.no_grad():
                for b, value in zip(buffers, saved):
                    b.copy_(value)


def pose_view(images: torch.Tensor, front_only: bool = False, scale: float = 1.0) -> torch.Tensor:
    """The pose net's view of a frame: ``(B, L, 3, h, w)`` lens images side by side (the 360 view) or
    the front lens alone, area-resized by ``scale`` to multiples of the encoder stride (``scale < 1``
    trades the pose net's cost, which falls with its square, for detail that ego-motion needs less
    than depth does)."""
    view = images[:, 0] if front_only or images.shape[1] == 1 else torch.cat(list(images.unbind(1)), dim=-1)
    if scale == 1:
        return view
    return torch.nn.functional.interpolate(view, pose_view_size(view.shape[-2:], scale), mode="area")


#: The error for ``model.pose_input=panorama`` with a camera predicted from the image.
PANORAMA_CAMERA_ERROR = (
    "model.pose_input=panorama: the camera ({}) is predicted from the image features, which the pose net "
    "does not have; use one that is not (camera=known_builtin, learned_global, learned_ucm, ...)"
)


def pose_input_view(mode: str, scale: float, cameras=None, R_fb: torch.Tensor | None = None):
    """The function ``images (B, L, 3, h, w) -> (B, 3, H, W)`` that makes f_pose's input: ``mode``
    ``spherical`` / ``front`` (:func:`pose_view`) or ``panorama`` (the frame as one equirectangular view
    read through the front and back ``cameras``, :mod:`depth360.geometry.panorama`; ``R_fb`` the
    front -> back lens rotation), at ``scale`` of the side-by-side view's pixels."""
    if mode != "panorama":
        return partial(pose_view, front_only=mode == "front", scale=scale)
    from depth360.geometry.panorama import panorama_grids, panorama_view

    grids: dict[tuple[int, int], tuple] = {}  # by size: one lookup serves every frame of a batch

    def view(images: torch.Tensor) -> torch.Tensor:
        size = pose_view_size((images.shape[-2], images.shape[1] * images.shape[-1]), scale)
        if size not in grids:
            with torch.no_grad():  # the lens learns from the warps, not through the pose net's input
                grids[size] = panorama_grids(cameras, R_fb, size)
        return panorama_view(images, grids[size])

    return view


def pose_view_size(size: Sequence[int], scale: float) -> tuple[int, int]:
    """``(h, w)`` of the pose net's view of a ``size`` image at ``scale``: multiples of the encoder
    stride (at least one)."""
    return tuple(max(ENCODER_STRIDE, ENCODER_STRIDE * round(d * scale / ENCODER_STRIDE)) for d in size)


def ordered_pose(
    pose_net: PoseNet, target: torch.Tensor, source: torch.Tensor, offset: torch.Tensor
) -> torch.Tensor:
    """T (target -> source points) of ``(B, 3, H, W)`` views and the source's frame ``offset (B,)``.

    As monodepth2, the pose net always sees the pair in temporal order and the transform is
    inverted for sources before the target.
    """
    from depth360.geometry.transforms import invert_transform, pose_from_axis_angle

    before = (offset < 0).view(-1, 1, 1, 1)
    first, second = torch.where(before, source, target), torch.where(before, target, source)
    axis_angle, translation = pose_net(first, second)
    T = pose_from_axis_angle(axis_angle, translation)
    return torch.where(before.view(-1, 1, 1), invert_transform(T), T)
