"""Camera providers: where the camera of each lens comes from, one ``nn.Module`` per kind.

Every provider answers the same call, ``provider(features, batch) -> [camera of lens 0, ...]``, and owns
what it needs (the learned head's weights, the known lens's breakpoints, the fixed pinhole K) as its
parameters or buffers, so the training module and the deployable model
(:class:`depth360.inference.Depth360Deploy`) build their cameras the same way:

* :class:`LearnedCamera` - the paper's f_cam: the axisymmetric model predicted per image by
  :class:`~depth360.nets.CameraHead` from the depth encoder's last features;
* :class:`KnownCamera` - the axisymmetric model of calibrated lenses (equal-interval b, fixed
  h, r, o: the "known" rows);
* :class:`HalfSphere` - the monodepth2 baseline's half-sphere model;
* :class:`Pinhole` - a fixed normalised K, or each sample's intrinsics from the batch.

:func:`camera_provider` builds the one a :class:`~depth360.config.CameraConfig` names.

Fixed cameras of a horizontally mirrored sample (``flipped``) mirror their principal point; the
learned camera sees the mirrored image and needs nothing.
"""

from __future__ import annotations

import torch
from torch import nn

from depth360.cameras.axisymmetric import AxisymmetricCamera
from depth360.cameras.base import CameraModel
from depth360.cameras.half_sphere import HalfSphereCamera
from depth360.cameras.known import axisymmetric_from_lens
from depth360.cameras.lenses import Lens
from depth360.cameras.pinhole import PinholeCamera
from depth360.config import LENS_NAMES, CameraConfig
from depth360.nets.camera_head import CameraHead


class CameraProvider(nn.Module):
    """Base class: ``forward(features, batch, ...)`` -> one camera batch per lens.

    Args of :meth:`forward`:
        features: ``(B * L, C, h', w')`` last depth-encoder features, ordered sample-major (sample b's
            lens l at ``b * L + l``); only the learned camera reads them (None elsewhere is fine).
        batch: B.
        flipped: ``(B,)`` bool, the sample was mirrored (fixed cameras mirror their principal point).
        features_flip: features of the mirrored images for flip-averaging (learned, evaluation).
        intrinsics: ``(B, L, 4)`` normalised (fx, fy, cx, cy) of the unmirrored images (pinhole
            cameras with intrinsics from the batch).
        frozen: the learned camera's output is detached (camera warm-up) but stays in the graph.
    """

    #: The camera is predicted from the image features (and can be flip-averaged at evaluation).
    uses_features: bool = False

    def __init__(self, n_lenses: int) -> None:
        super().__init__()
        self.n_lenses = n_lenses
        # Follows the module's device and dtype (cameras without buffers of their own build on it).
        self.register_buffer("_anchor", torch.zeros(()), persistent=False)

    @property
    def dtype(self) -> torch.dtype:
        return self._anchor.dtype

    @property
    def device(self) -> torch.device:
        return self._anchor.device

    def mirror_sign(self, flipped: torch.Tensor | None, batch: int) -> torch.Tensor | None:
        """``(B, 1)``: -1 for mirrored samples, +1 otherwise (None without ``flipped``)."""
        if flipped is None:
            return None
        return 1.0 - 2.0 * flipped.to(self.dtype).view(batch, 1)

    def forward(
        self,
        features: torch.Tensor | None,
        batch: int,
        flipped: torch.Tensor | None = None,
        features_flip: torch.Tensor | None = None,
        intrinsics: torch.Tensor | None = None,
        frozen: bool = False,
    ) -> list[CameraModel]:
        raise NotImplementedError


class LearnedCamera(CameraProvider):
    """f_cam: the axisymmetric camera of each image from its last encoder features (``head``)."""

    uses_features = True

    def __init__(self, cfg: CameraConfig, n_lenses: int, lens_size: tuple[int, int]) -> None:
        super().__init__(n_lenses)
        self.cfg = cfg
        self.head = CameraHead.for_image_size(lens_size, cfg.n_segments)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        cfg = self.cfg
        if features_flip is not None:
            params = self.head.forward_flip_averaged(features, features_flip)
        else:
            params = self.head(features)
        if frozen:
            # Frozen but still in the graph (DDP expects a gradient, here zero, for every parameter).
            params = params.detach() + 0.0 * params
        params = params.view(batch, self.n_lenses, -1)
        return [
            AxisymmetricCamera.from_network(
                params[:, lens],
                r_range=cfg.r_range,
                o_range=cfg.o_range,
                slope_scale=cfg.slope_scale,
                min_width=cfg.min_width,
                lookup=cfg.lookup,  # type: ignore[arg-type]
            )
            for lens in range(self.n_lenses)
        ]


class KnownCamera(CameraProvider):
    """The axisymmetric model of calibrated lenses; buffers ``b, h, r, o`` of shape ``(L, ...)``."""

    def __init__(self, cfg: CameraConfig, n_lenses: int) -> None:
        super().__init__(n_lenses)
        known = cfg.known or {}
        names = LENS_NAMES[:n_lenses] if n_lenses == 2 else (next(iter(known)),)
        missing = [n for n in names if n not in known]
        if missing:
            raise ValueError(f"camera.known: missing lens(es) {missing}; expected keys {list(names)}")
        cams = [axisymmetric_from_lens(Lens.from_dict(known[n]), cfg.n_segments) for n in names]
        self.lookup = cfg.lookup
        self.register_buffer("b", torch.cat([c.b for c in cams]), persistent=False)
        self.register_buffer("h", torch.cat([c.h for c in cams]), persistent=False)
        self.register_buffer("r", torch.cat([c.r for c in cams]), persistent=False)
        self.register_buffer("o", torch.cat([c.o for c in cams]), persistent=False)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        sign = self.mirror_sign(flipped, batch)
        cams = []
        for lens in range(self.n_lenses):
            b, h, r = (t[lens].expand(batch, -1) for t in (self.b, self.h, self.r))
            o = self.o[lens].expand(batch, -1).clone()
            if sign is not None:
                o[:, :1] = o[:, :1] * sign
            cams.append(AxisymmetricCamera(b, h, r, o, lookup=self.lookup, validate=False))  # type: ignore[arg-type]
        return cams


class HalfSphere(CameraProvider):
    """monodepth2's half-sphere model (nothing to learn, nothing to mirror)."""

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        return [HalfSphereCamera(batch, device=self.device, dtype=self.dtype) for _ in range(self.n_lenses)]


class Pinhole(CameraProvider):
    """A pinhole camera: the fixed normalised K of ``cfg.pinhole`` (buffer ``K``), or each sample's
    intrinsics from the batch (``cfg.pinhole_from_batch``)."""

    def __init__(self, cfg: CameraConfig, n_lenses: int) -> None:
        super().__init__(n_lenses)
        self.from_batch = bool(cfg.pinhole_from_batch)
        K = None
        if not self.from_batch:
            fx, fy, cx, cy = cfg.pinhole  # type: ignore[misc]
            K = PinholeCamera.from_normalised(fx, fy, cx, cy).K[0]
        self.register_buffer("K", K, persistent=False)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        if self.from_batch:
            if intrinsics is None:
                raise ValueError(
                    "batch.intrinsics: camera.pinhole_from_batch needs (B, L, 4) intrinsics in the batch"
                )
            Ks = []
            for lens in range(self.n_lenses):
                fx, fy, cx, cy = intrinsics[:, lens].to(self.dtype).unbind(-1)
                K = torch.zeros(batch, 3, 3, device=self.device, dtype=self.dtype)
                K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = fx, fy, cx, cy, 1.0
                Ks.append(K)
        else:
            Ks = [self.K.expand(batch, 3, 3).clone() for _ in range(self.n_lenses)]
        sign = self.mirror_sign(flipped, batch)
        if sign is not None:
            for K in Ks:
                K[:, 0, 2] = K[:, 0, 2] * sign[:, 0]
        return [PinholeCamera(K) for K in Ks]


def camera_provider(cfg: CameraConfig, n_lenses: int, lens_size: tuple[int, int]) -> CameraProvider:
    """The provider of ``cfg.model`` (``learned``, ``known``, ``half_sphere`` or ``pinhole``)."""
    if cfg.model == "learned":
        return LearnedCamera(cfg, n_lenses, lens_size)
    if cfg.model == "known":
        return KnownCamera(cfg, n_lenses)
    if cfg.model == "half_sphere":
        return HalfSphere(n_lenses)
    return Pinhole(cfg, n_lenses)


__all__ = [
    "CameraProvider",
    "HalfSphere",
    "KnownCamera",
    "LearnedCamera",
    "Pinhole",
    "camera_provider",
]
