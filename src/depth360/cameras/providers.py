"""Camera providers: where the camera of each lens comes from, one ``nn.Module`` per kind.

Every provider answers the same call, ``provider(features, batch) -> [camera of lens 0, ...]``, and owns
what it needs (the learned head's weights, the known lens's breakpoints, the fixed pinhole K) as its
parameters or buffers, so the training module and the deployable model
(:class:`depth360.inference.Depth360Deploy`) build their cameras the same way:

* :class:`LearnedCamera` - the paper's f_cam: the axisymmetric model predicted per image by
  :class:`~depth360.nets.CameraHead` from the depth encoder's last features;
* :class:`GlobalCamera` - the axisymmetric model as learnable parameters of each lens (no head);
* :class:`GlobalParametricCamera` - a UCM, EUCM or double-sphere camera with learnable intrinsics
  per lens (:mod:`depth360.cameras.parametric`);
* :class:`KnownCamera` - the axisymmetric model of calibrated lenses (equal-interval b, fixed
  h, r, o: the "known" rows);
* :class:`HalfSphere` - the monodepth2 baseline's half-sphere model;
* :class:`Pinhole` - a fixed normalised K, or each sample's intrinsics from the batch.

:func:`camera_provider` builds the one a :class:`~depth360.config.CameraConfig` names.

Fixed and global cameras of a horizontally mirrored sample (``flipped``) mirror their principal
point. The learned head sees the mirrored image: under ``camera.flip_mode=image`` (the paper) its
prediction is used as it is, under ``mirror_o`` its o_x is mirrored, so it always predicts the lens's
own camera.
"""

from __future__ import annotations

import torch
from torch import nn

from depth360.cameras.axisymmetric import AxisymmetricCamera
from depth360.cameras.base import CameraModel
from depth360.cameras.half_sphere import HalfSphereCamera
from depth360.cameras.known import axisymmetric_from_lens
from depth360.cameras.lenses import Lens
from depth360.cameras.parametric import PARAM_NAMES, ParametricCamera, initial_parameters
from depth360.cameras.pinhole import PinholeCamera
from depth360.config import LENS_NAMES, CameraConfig
from depth360.nets.camera_head import CameraHead, flip_params


def mirror_x(t: torch.Tensor, sign: torch.Tensor | None, column: int = 0) -> torch.Tensor:
    """``t (B, P)`` with column ``column`` multiplied by ``sign (B, 1)`` (out of place: autograd-safe)."""
    if sign is None:
        return t
    return torch.cat([t[:, :column], t[:, column : column + 1] * sign, t[:, column + 1 :]], dim=1)


def _frozen(t: torch.Tensor, frozen: bool) -> torch.Tensor:
    # Frozen but still in the graph (DDP expects a gradient, here zero, for every parameter).
    return t.detach() + 0.0 * t if frozen else t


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
    #: Length of each camera's ``to_vector()`` (what the evaluation's mean camera averages); None:
    #: the camera has nothing to compare with a true lens.
    vector_size: int | None = None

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
        self.vector_size = 2 * (cfg.n_segments + 1) + 4
        self.head = CameraHead.for_image_size(lens_size, cfg.n_segments)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        mirror_o = self.cfg.flip_mode == "mirror_o"
        params = self.head(features)
        if features_flip is not None:
            # Under mirror_o the head predicts the lens's own camera from either image; under the
            # paper's rule its prediction for the mirrored image is the mirrored camera.
            other = self.head(features_flip)
            params = 0.5 * (params + (other if mirror_o else flip_params(other)))
        params = _frozen(params, frozen).view(batch, self.n_lenses, -1)
        if mirror_o and flipped is not None:
            mirrored = flip_params(params.flatten(0, 1)).view_as(params)
            params = torch.where(flipped.view(batch, 1, 1), mirrored, params)
        return [axisymmetric_from_network(params[:, lens], self.cfg) for lens in range(self.n_lenses)]


def axisymmetric_from_network(params: torch.Tensor, cfg: CameraConfig) -> AxisymmetricCamera:
    """:meth:`AxisymmetricCamera.from_network` of ``(B, 2 N + 4)`` values in (0, 1) with ``cfg``'s ranges."""
    return AxisymmetricCamera.from_network(
        params,
        r_range=cfg.r_range,
        o_range=cfg.o_range,
        slope_scale=cfg.slope_scale,
        min_width=cfg.min_width,
        lookup=cfg.lookup,  # type: ignore[arg-type]
    )


class GlobalCamera(CameraProvider):
    """The axisymmetric model as learnable parameters of each lens, shared by every image: ``logits
    (L, 2 N + 4)``, through the sigmoid the head's output layout. Zero logits are the head's initial
    (mid-range) lens. A mirrored sample mirrors o_x."""

    def __init__(self, cfg: CameraConfig, n_lenses: int) -> None:
        super().__init__(n_lenses)
        self.cfg = cfg
        self.vector_size = 2 * (cfg.n_segments + 1) + 4
        self.logits = nn.Parameter(torch.zeros(n_lenses, 2 * cfg.n_segments + 4))

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        params = _frozen(torch.sigmoid(self.logits), frozen)
        sign = self.mirror_sign(flipped, batch)
        cams = []
        for lens in range(self.n_lenses):
            cam = axisymmetric_from_network(params[lens : lens + 1].expand(batch, -1), self.cfg)
            o = mirror_x(cam.o, sign)
            cams.append(AxisymmetricCamera(cam.b, cam.h, cam.r, o, lookup=cam.lookup, validate=False))
        return cams


class GlobalParametricCamera(CameraProvider):
    """A UCM, EUCM or double-sphere camera per lens with learnable intrinsics (vidar's learned
    cameras): ``raw (L, P)``, zero at the :func:`~depth360.cameras.parametric.initial_parameters`.
    Focal lengths and EUCM's beta are ``initial * exp(raw)`` (positive), alpha ``sigmoid(logit(0.5) +
    raw)`` (in (0, 1)), principal point and DS's xi ``initial + raw``. A mirrored sample mirrors cx."""

    def __init__(self, cfg: CameraConfig, n_lenses: int, model: str) -> None:
        super().__init__(n_lenses)
        if model not in PARAM_NAMES:
            raise ValueError(
                f"camera.model: no parametric model {model!r}; expected one of {sorted(PARAM_NAMES)}"
            )
        self.model = model
        self.names = PARAM_NAMES[model]
        self.vector_size = len(self.names)
        self.register_buffer("initial", torch.tensor(initial_parameters(model)), persistent=False)
        self.raw = nn.Parameter(torch.zeros(n_lenses, len(self.names)))

    def intrinsics(self) -> torch.Tensor:
        """``(L, P)`` the current intrinsics of each lens."""
        cols = []
        for i, name in enumerate(self.names):
            raw, init = self.raw[:, i], self.initial[i]
            if name in ("fx", "fy", "beta"):
                cols.append(init * torch.exp(raw))
            elif name == "alpha":
                cols.append(torch.sigmoid(torch.logit(init) + raw))
            else:
                cols.append(init + raw)
        return torch.stack(cols, dim=1)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        params = _frozen(self.intrinsics(), frozen)
        sign = self.mirror_sign(flipped, batch)
        cx = self.names.index("cx")
        return [
            ParametricCamera(mirror_x(params[lens : lens + 1].expand(batch, -1), sign, cx), self.model)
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
        self.vector_size = 2 * (cfg.n_segments + 1) + 4
        self.register_buffer("b", torch.cat([c.b for c in cams]), persistent=False)
        self.register_buffer("h", torch.cat([c.h for c in cams]), persistent=False)
        self.register_buffer("r", torch.cat([c.r for c in cams]), persistent=False)
        self.register_buffer("o", torch.cat([c.o for c in cams]), persistent=False)

    def forward(self, features, batch, flipped=None, features_flip=None, intrinsics=None, frozen=False):
        sign = self.mirror_sign(flipped, batch)
        cams = []
        for lens in range(self.n_lenses):
            b, h, r = (t[lens].expand(batch, -1) for t in (self.b, self.h, self.r))
            o = mirror_x(self.o[lens].expand(batch, -1), sign)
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
    """The provider of ``cfg.model`` (:data:`depth360.config.CAMERA_MODELS`)."""
    if cfg.model == "learned":
        return LearnedCamera(cfg, n_lenses, lens_size)
    if cfg.model == "learned_global":
        return GlobalCamera(cfg, n_lenses)
    if cfg.model.startswith("learned_"):
        return GlobalParametricCamera(cfg, n_lenses, cfg.model.removeprefix("learned_"))
    if cfg.model == "known":
        return KnownCamera(cfg, n_lenses)
    if cfg.model == "half_sphere":
        return HalfSphere(n_lenses)
    return Pinhole(cfg, n_lenses)


__all__ = [
    "CameraProvider",
    "GlobalCamera",
    "GlobalParametricCamera",
    "HalfSphere",
    "KnownCamera",
    "LearnedCamera",
    "Pinhole",
    "camera_provider",
]
