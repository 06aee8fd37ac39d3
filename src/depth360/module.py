"""The Depth360 LightningModule: depth, pose and camera networks and the full objective J.

    J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm          (eq. jall)

The training step reads like the paper (Fig. 2):

1. depth of frame A's lens images (``f_depth``) and the camera of each lens (``f_cam``),
2. the pose T_AB between A^f and each source B^f (``f_pose``),
3. :meth:`Depth360Module.reconstructions` - the one place that builds the warps of eq. (trans):
   Q^{B^beta}_{A^alpha} = T_beta T_AB T_alpha^-1 Q_{A^alpha}, projected by lens beta's camera and
   sampled from I_{B^beta},
4. one function per loss term (:mod:`depth360.losses`), weighted and switched by config.

Every ablation of Table I is a config: switches in :class:`LossConfig`, the camera in
:class:`CameraConfig` (learned axisymmetric, known lens, half-sphere, pinhole).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import kornia.augmentation as KA
import lightning as L
import torch
import torch.nn.functional as F
from torch import nn

from depth360.cameras import (
    AxisymmetricCamera,
    CameraModel,
    HalfSphereCamera,
    Lens,
    PinholeCamera,
    axisymmetric_from_lens,
)
from depth360.geometry import CameraRig, footprint_disc, footprint_points, pose_from_axis_angle, sparse_depth
from depth360.geometry.transforms import invert_transform, transform_points
from depth360.losses import (
    alhashim_depth_loss,
    blended_image_loss,
    footprint_consistency_loss,
    identity_errors,
    lower_boundary_loss,
    pose_loss,
    smoothness_loss,
)
from depth360.metrics import ATEMetric, DepthMetrics, MeanCamera, camera_errors, masked_median
from depth360.nets import CameraHead, DepthDecoder, PoseNet, ResnetEncoder, depth_to_disp, disp_to_depth
from depth360.utils.checks import check_finite
from depth360.utils.rng import seeded_rng


# ---------------------------------------------------------------------------------------- configs
def from_mapping(cls, data: Mapping | None, where: str):
    """Build a config dataclass, rejecting unknown keys by name."""
    data = dict(data or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(names)}")
    return cls(**data)


@dataclass
class CameraConfig:
    """Which camera model the warps use.

    ``model``: ``learned`` (the paper's axisymmetric model predicted by f_cam per image),
    ``known`` (axisymmetric from calibrated lenses, the "known" rows: equal-interval b, fixed h, r, o),
    ``half_sphere`` (the monodepth2 baseline's model, eqs. XY_app/xy_app), ``pinhole`` (fixed K).
    """

    model: str = "learned"
    n_segments: int = 32
    r_range: tuple[float, float] = (0.5, 1.5)
    o_range: float = 1.0
    slope_scale: float | None = None
    min_width: float = 0.02
    lookup: str = "active"
    #: ``known``: one lens dict per lens (``Lens.to_dict()``), e.g. ``{front: {...}, back: {...}}``.
    known: dict | None = None
    #: ``pinhole``: normalised (fx, fy, cx, cy) (see depth360.cameras.lenses).
    pinhole: tuple[float, float, float, float] | None = None
    #: ``pinhole``: take each sample's intrinsics from the batch (``intrinsics (B, L, 4)``, e.g. KITTI's
    #: calib files or Cityscapes' camera JSON) instead of ``pinhole``.
    pinhole_from_batch: bool = False
    #: Average the prediction of an image and of its horizontal flip at evaluation (ExAug release).
    flip_average_at_eval: bool = True

    def __post_init__(self) -> None:
        if self.model not in ("learned", "known", "half_sphere", "pinhole"):
            raise ValueError(
                f"camera.model: expected learned, known, half_sphere or pinhole, got {self.model!r}"
            )
        if self.model == "known" and not self.known:
            raise ValueError("camera.known: the 'known' camera needs one lens dict per lens (front, back)")
        if (
            self.model == "pinhole"
            and not self.pinhole_from_batch
            and (self.pinhole is None or len(self.pinhole) != 4)
        ):
            raise ValueError("camera.pinhole: expected normalised (fx, fy, cx, cy)")
        self.r_range = tuple(self.r_range)  # type: ignore[assignment]


@dataclass
class LossConfig:
    """Weights and switches of J (paper values by default, NOTES §1, §4)."""

    ssim_weight: float = 0.85
    l1_weight: float = 0.15
    lambda_depth: float = 1.0
    lambda_floor: float = 0.1
    lambda_pose: float = 1.0
    lambda_smooth: float = 0.001
    image: bool = True  # J_bimg
    depth: bool = True  # J_depth (simulator GT)
    fcl: bool = True  # J_fcl
    lbl: bool = True  # J_lbl
    pose: bool = True  # J_pose
    smooth: bool = True  # J_sm
    blending: bool = True  # min over B's front and back lens; False: same lens only
    automask: bool = False  # monodepth2's auto-masking (single-camera mode)
    scales: tuple[int, ...] = (0, 1, 2, 3)
    #: How J_bimg reads the coarser scales' disparities: ``upsample`` (monodepth2: each disparity is
    #: upsampled and the images are compared at the input resolution) or ``pyramid`` (monodepth /
    #: SfMLearner: scale s warps images area-downsampled by 2^s, so a depth error moves a pixel 2^s
    #: times less there and the coarse scales' gradients reach further; about 3x cheaper).
    image_scales: str = "upsample"
    #: Let J_lbl's gradient reach the camera (the paper: J_lbl is a function of the point cloud, so of
    #: depth and camera). False bounds the depth only; on the simulator that did not keep the learned
    #: lens closer to the truth and cost depth accuracy (README, "Design decisions").
    lbl_camera_grad: bool = True
    footprint_diameter: float = 0.5
    footprint_points: int = 1400
    depth_l1_weight: float = 0.1  # Alhashim et al.'s weights
    depth_grad_weight: float = 1.0
    depth_ssim_weight: float = 1.0

    def __post_init__(self) -> None:
        self.scales = tuple(int(s) for s in self.scales)
        if not self.scales or min(self.scales) < 0 or max(self.scales) > 3:
            raise ValueError(f"loss.scales: expected a non-empty subset of 0..3, got {self.scales}")
        if self.image_scales not in ("upsample", "pyramid"):
            raise ValueError(
                f"loss.image_scales: expected 'upsample' or 'pyramid', got {self.image_scales!r}"
            )


@dataclass
class EvalConfig:
    min_depth: float = 1e-3
    max_depth: float = 20.0
    #: The ``z80`` view: Z-depth of the rays within this angle of the optical axis.
    z_max_angle_deg: float = 80.0
    #: Oracle and constant rows beside every test table (same metric path as the model's).
    reference_rows: bool = True
    #: Report metrics both without and with median scaling (the paper's † rows use the latter).
    median_scaling: tuple[bool, ...] = (False, True)
    camera_error_size: int = 256


@dataclass
class OptimConfig:
    lr: float = 1e-4
    weight_decay: float = 0.0
    #: StepLR after this many epochs (monodepth2: 15 of 20); None keeps the rate constant.
    step_size: int | None = None
    gamma: float = 0.1
    #: Learning rate of the camera head relative to ``lr`` (1 = the paper's single rate).
    camera_lr_scale: float = 1.0
    #: Steps during which the camera head is frozen at its initial (mid-range) lens while the depth
    #: and pose networks find their feet (0 = train it from the start, as the paper).
    camera_warmup_steps: int = 0


@dataclass
class AugmentConfig:
    """monodepth2's colour augmentation of the network inputs (the loss targets stay unchanged)."""

    color_prob: float = 0.5
    brightness: float = 0.2
    contrast: float = 0.2
    saturation: float = 0.2
    hue: float = 0.1


LENS_NAMES = ("front", "back")
#: Depth views of every evaluation set: ``main`` (range where GT range exists - the headline on
#: fisheye data - else Z), ``z80`` (Z-depth of rays within ``z_max_angle_deg`` of the axis), ``z``
#: (Z over the whole image circle: the paper's metric, secondary), ``floor`` (main, floor pixels).
EVAL_VIEWS = ("main", "z80", "z", "floor")
#: Reference rows of the test tables (see :meth:`Depth360Module._reference_views`).
REFERENCE_VIEWS = ("oracle", "oracle_z80", "constant", "constant_z80")


# ---------------------------------------------------------------------------------------- module
class Depth360Module(L.LightningModule):
    """Depth, pose and camera networks trained with J.

    Args:
        lens_size: ``(h, w)`` of one lens image fed to the networks.
        n_lenses: 2 for the dual-fisheye camera (front | back), 1 for a single camera.
        num_layers: ResNet depth of the depth and pose encoders (18 in the paper).
        depth_weights, pose_weights: optional local torchvision ResNet weight files.
        min_depth, max_depth: range of ``disp_to_depth`` (indoor 0.1-20 m, KITTI 0.1-100 m).
        depth_output: what the depth network predicts: ``range`` (distance along the ray, the
            fisheye default: it stays >= the nearest surface everywhere, while Z -> 0 at the 90-degree
            rim and a ``min_depth`` clamp on Z would cut off valid GT there) or ``z`` (the paper's and
            monodepth2's Z-depth; pinhole cameras; the default here, the built-in config picks range).
        init_depth: the depth (in ``depth_output``'s sense) the untrained network predicts, e.g. the
            median depth of the domain (the decoder's output biases are set to it); None keeps
            monodepth2's init (sigmoid 0.5, i.e. ~2 * min_depth).
        pose_input: ``spherical`` (both lenses side by side, the full 360 view) or ``front``.
        pose_input_scale: the pose net sees its images area-resized by this factor (1 = the paper;
            ego-motion needs less resolution than depth, and the pose net's cost falls with its square).
        pose_source: ``net`` (f_pose, the paper) or ``reference``: T_AB taken from the batch's
            reference motion (integrated velocities; exact on the simulator), for experiments that
            learn depth with the pose given (the self-supervision ladder's first rung).
        rig, camera, loss, optim, augment, evaluation: see the config dataclasses.
        log_images_every_n_steps: image panels for the dashboards (0 = never).
    """

    def __init__(
        self,
        lens_size: tuple[int, int] = (128, 128),
        n_lenses: int = 2,
        num_layers: int = 18,
        depth_weights: str | None = None,
        pose_weights: str | None = None,
        min_depth: float = 0.1,
        max_depth: float = 20.0,
        depth_output: str = "z",
        init_depth: float | None = None,
        pose_input: str = "spherical",
        pose_input_scale: float = 1.0,
        pose_source: str = "net",
        rig: Mapping | None = None,
        camera: Mapping | None = None,
        loss: Mapping | None = None,
        optim: Mapping | None = None,
        augment: Mapping | None = None,
        evaluation: Mapping | None = None,
        log_images_every_n_steps: int = 0,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        if n_lenses not in (1, 2):
            raise ValueError(f"n_lenses: expected 1 or 2, got {n_lenses}")
        if pose_input not in ("spherical", "front"):
            raise ValueError(f"pose_input: expected 'spherical' or 'front', got {pose_input!r}")
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        if self.lens_size[0] % 32 or self.lens_size[1] % 32 or min(self.lens_size) < 64:
            # The decoder's reflection padding needs >= 2 pixels at the encoder's stride 32.
            raise ValueError(f"lens_size: expected multiples of 32 and >= 64, got {self.lens_size}")
        self.n_lenses = n_lenses
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        if depth_output not in ("range", "z"):
            raise ValueError(f"model.depth_output: expected 'range' or 'z', got {depth_output!r}")
        if pose_source not in ("net", "reference"):
            raise ValueError(f"model.pose_source: expected 'net' or 'reference', got {pose_source!r}")
        if init_depth is not None and not self.min_depth < float(init_depth) < self.max_depth:
            raise ValueError(
                f"model.init_depth: expected a depth inside (min_depth, max_depth) = "
                f"({self.min_depth}, {self.max_depth}), got {init_depth}"
            )
        self.depth_output, self.pose_source = depth_output, pose_source
        if not 0 < pose_input_scale <= 1:
            raise ValueError(f"model.pose_input_scale: expected a factor in (0, 1], got {pose_input_scale}")
        self.pose_input, self.pose_input_scale = pose_input, float(pose_input_scale)
        self.rig = CameraRig(**dict(rig or {}))
        self.camera_cfg: CameraConfig = from_mapping(CameraConfig, camera, "camera")
        self.loss_cfg: LossConfig = from_mapping(LossConfig, loss, "loss")
        self.optim_cfg: OptimConfig = from_mapping(OptimConfig, optim, "optim")
        self.augment_cfg: AugmentConfig = from_mapping(AugmentConfig, augment, "augment")
        self.eval_cfg: EvalConfig = from_mapping(EvalConfig, evaluation, "evaluation")
        self.log_images_every_n_steps = log_images_every_n_steps
        if self.loss_cfg.blending and n_lenses == 1:
            self.loss_cfg.blending = False  # nothing to blend with a single camera
        if pose_source == "reference" and self.loss_cfg.pose:
            raise ValueError(
                "loss.pose: J_pose trains f_pose, but model.pose_source=reference takes the pose from "
                "the data; set loss.pose=false (or model.pose_source=net)"
            )

        # Networks (monodepth2's structure; f_cam on the depth encoder's last features).
        self.depth_encoder = ResnetEncoder(num_layers, 1, depth_weights)
        self.depth_decoder = DepthDecoder(self.depth_encoder.num_ch_enc, scales=(0, 1, 2, 3))
        if init_depth is not None:
            self.depth_decoder.init_output(
                float(depth_to_disp(torch.tensor(float(init_depth)), self.min_depth, self.max_depth))
            )
        # Only the networks the objective trains (DDP rejects parameters without gradients): the
        # Alhashim et al. row, J_depth alone, has no pose network.
        self.pose_net = (
            PoseNet(num_layers, pose_weights)
            if (self.loss_cfg.image or self.loss_cfg.pose) and pose_source == "net"
            else None
        )
        self.camera_head = (
            CameraHead.for_image_size(self.lens_size, self.camera_cfg.n_segments)
            if self.camera_cfg.model == "learned"
            else None
        )
        self._register_fixed_camera()
        self.register_buffer("T_fb", self.rig.T_fb(), persistent=False)
        self.register_buffer("T_rf", self.rig.T_rf(), persistent=False)
        self.register_buffer("T_rb", self.rig.T_rb(), persistent=False)
        disc = footprint_disc(self.loss_cfg.footprint_diameter, self.loss_cfg.footprint_points)
        self.register_buffer("footprint", disc, persistent=False)
        a = self.augment_cfg
        self.color_aug = KA.ColorJitter(a.brightness, a.contrast, a.saturation, a.hue, p=a.color_prob)
        self.val_metrics = nn.ModuleDict()
        self.test_metrics = nn.ModuleDict()
        self._test_names: list[str] = []
        self._test_lenses: list[list[Lens] | None] = []
        self._skipped = 0

    # ------------------------------------------------------------------ cameras
    def _register_fixed_camera(self) -> None:
        cfg = self.camera_cfg
        if cfg.model == "known":
            names = LENS_NAMES[: self.n_lenses] if self.n_lenses == 2 else (next(iter(cfg.known)),)
            missing = [n for n in names if n not in cfg.known]
            if missing:
                raise ValueError(f"camera.known: missing lens(es) {missing}; expected keys {list(names)}")
            cams = [axisymmetric_from_lens(Lens.from_dict(cfg.known[n]), cfg.n_segments) for n in names]
            for key in "bhro":
                self.register_buffer(
                    f"known_{key}", torch.cat([getattr(c, key) for c in cams]), persistent=False
                )
        elif cfg.model == "pinhole" and not cfg.pinhole_from_batch:
            fx, fy, cx, cy = cfg.pinhole
            self.register_buffer(
                "pinhole_K", PinholeCamera.from_normalised(fx, fy, cx, cy).K[0], persistent=False
            )

    def predict_cameras(
        self,
        features: torch.Tensor | None,
        batch: int,
        flipped: torch.Tensor | None = None,
        features_flip=None,
        intrinsics: torch.Tensor | None = None,
    ) -> list[CameraModel]:
        """One camera batch per lens.

        Args:
            features: ``(B * L, 512, h', w')`` last depth-encoder features (learned camera only),
                ordered sample-major (sample b's lens l at ``b * L + l``).
            batch: B.
            flipped: ``(B,)`` bool, the sample was mirrored (fixed cameras mirror their principal point).
            features_flip: features of the mirrored images for flip-averaging (learned, evaluation).
            intrinsics: ``(B, L, 4)`` normalised (fx, fy, cx, cy) of the unmirrored images
                (``camera.pinhole_from_batch``).
        """
        cfg, n = self.camera_cfg, self.n_lenses
        if cfg.model == "learned":
            if features_flip is not None:
                params = self.camera_head.forward_flip_averaged(features, features_flip)
            else:
                params = self.camera_head(features)
            if (
                self.training
                and self._trainer is not None
                and self.global_step < self.optim_cfg.camera_warmup_steps
            ):
                # Frozen but still in the graph (DDP expects a gradient, here zero, for every parameter).
                params = params.detach() + 0.0 * params
            params = params.view(batch, n, -1)
            return [
                AxisymmetricCamera.from_network(
                    params[:, lens],
                    r_range=cfg.r_range,
                    o_range=cfg.o_range,
                    slope_scale=cfg.slope_scale,
                    min_width=cfg.min_width,
                    lookup=cfg.lookup,  # type: ignore[arg-type]
                )
                for lens in range(n)
            ]
        sign = None
        if flipped is not None:
            sign = 1.0 - 2.0 * flipped.to(self.dtype_).view(batch, 1)
        if cfg.model == "known":
            cams = []
            for lens in range(n):
                b, h = (getattr(self, f"known_{k}")[lens].expand(batch, -1) for k in "bh")
                r = self.known_r[lens].expand(batch, -1)
                o = self.known_o[lens].expand(batch, -1).clone()
                if sign is not None:
                    o[:, :1] = o[:, :1] * sign
                cams.append(AxisymmetricCamera(b, h, r, o, lookup=cfg.lookup, validate=False))  # type: ignore[arg-type]
            return cams
        if cfg.model == "half_sphere":
            return [HalfSphereCamera(batch, device=self.device, dtype=self.dtype_) for _ in range(n)]
        if cfg.pinhole_from_batch:
            if intrinsics is None:
                raise ValueError(
                    "batch.intrinsics: camera.pinhole_from_batch needs (B, L, 4) intrinsics in the batch"
                )
            Ks = []
            for lens in range(n):
                fx, fy, cx, cy = intrinsics[:, lens].to(self.dtype_).unbind(-1)
                K = torch.zeros(batch, 3, 3, device=self.device, dtype=self.dtype_)
                K[:, 0, 0], K[:, 1, 1], K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = fx, fy, cx, cy, 1.0
                Ks.append(K)
        else:
            Ks = [self.pinhole_K.expand(batch, 3, 3).clone() for _ in range(n)]
        if sign is not None:
            for K in Ks:
                K[:, 0, 2] = K[:, 0, 2] * sign[:, 0]
        return [PinholeCamera(K) for K in Ks]

    @property
    def dtype_(self) -> torch.dtype:
        return self.T_fb.dtype

    # ------------------------------------------------------------------ networks
    def predict_depth(self, images: torch.Tensor) -> tuple[list[torch.Tensor], dict[int, torch.Tensor]]:
        """``images (N, 3, h, w)`` -> encoder features and ``{scale: disparity (N, 1, h/2^s, w/2^s)}``."""
        features = self.depth_encoder(images)
        return features, self.depth_decoder(features)

    def depth_at_input_size(self, disp: torch.Tensor) -> torch.Tensor:
        """Upsample a disparity to the lens size (monodepth2's multi-scale trick) and convert to the
        network's depth (range or Z, ``depth_output``)."""
        if disp.shape[-2:] != self.lens_size:
            disp = F.interpolate(disp, self.lens_size, mode="bilinear", align_corners=False)
        return disp_to_depth(disp, self.min_depth, self.max_depth)[1]

    def z_depth(self, depth: torch.Tensor, rays: torch.Tensor) -> torch.Tensor:
        """The network's depth ``(B, 1, h, w)`` as Z-depth along rays ``(B, 3, h, w)`` scaled to Z = 1.

        For ``depth_output=range``: Z = range / |ray| (the point is ``rays * Z`` either way).
        """
        if self.depth_output == "z":
            return depth
        return depth / torch.linalg.vector_norm(rays, dim=1, keepdim=True)

    def _pose_image(self, images: torch.Tensor) -> torch.Tensor:
        """``(B, L, 3, h, w)`` -> the pose net's view: lenses side by side, or the front lens."""
        view = (
            images[:, 0]
            if self.pose_input == "front" or self.n_lenses == 1
            else torch.cat(list(images.unbind(1)), dim=-1)
        )
        if self.pose_input_scale == 1:
            return view
        size = [max(32, 32 * round(d * self.pose_input_scale / 32)) for d in view.shape[-2:]]
        return F.interpolate(view, size, mode="area")

    def predict_pose(self, target: torch.Tensor, source: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        """T_AB (A^f -> B^f points) for ``(B, L, 3, h, w)`` images and the source ``offset (B,)``.

        As monodepth2, the pose net always sees the pair in temporal order and the transform is
        inverted for sources before the target.
        """
        if self.pose_net is None:
            raise RuntimeError(
                "predict_pose: this configuration trains no pose network (loss.image and loss.pose off)"
            )
        before = (offset < 0).view(-1, 1, 1, 1)
        a, b = self._pose_image(target), self._pose_image(source)
        first, second = torch.where(before, b, a), torch.where(before, a, b)
        axis_angle, translation = self.pose_net(first, second)
        T = pose_from_axis_angle(axis_angle, translation)
        return torch.where(before.view(-1, 1, 1), invert_transform(T), T)

    # ------------------------------------------------------------------ the warps (eq. trans)
    def lens_transform(self, lens: int) -> torch.Tensor:
        """``(4, 4)``: front lens frame -> frame of ``lens`` (T_fb for the back lens)."""
        return self.T_fb if lens == 1 else torch.eye(4, device=self.device, dtype=self.T_fb.dtype)

    def source_lenses(self, target_lens: int) -> list[int]:
        """Lenses of B that reconstruct lens ``target_lens`` of A: both with blending, else the same."""
        return list(range(self.n_lenses)) if self.loss_cfg.blending else [target_lens]

    def reconstructions(
        self,
        points: list[torch.Tensor],
        cameras: list[CameraModel],
        T_AB: torch.Tensor,
        sources: torch.Tensor,
        source_mask: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The reconstructions I_hat^{B^beta}_{A^alpha} of every target lens.

        Args:
            points: per target lens alpha, ``(B, 3, h, w)`` points Q_{A^alpha} in lens alpha's frame.
            cameras: per lens, its camera (the camera of lens beta projects into I_{B^beta}).
            T_AB: ``(B, S, 4, 4)`` A^f -> B^f for each source frame.
            sources: ``(B, S, L, 3, h, w)`` source images.
            source_mask: ``(B, L, 1, h, w)`` bool mask M of each lens (valid source pixels).

        Returns:
            recon ``(B, L, R, 3, h, w)`` and valid ``(B, L, R, 1, h, w)`` with R = S x (number of
            source lenses), ordered source-frame-major.
        """
        recon, valid = [], []
        n_src = sources.shape[1]
        for alpha, q in enumerate(points):
            T_alpha_inv = invert_transform(self.lens_transform(alpha).unsqueeze(0))[0]
            rec_a, val_a = [], []
            for s in range(n_src):
                for beta in self.source_lenses(alpha):
                    T = self.lens_transform(beta) @ T_AB[:, s] @ T_alpha_inv  # (B, 4, 4)
                    grid, in_view = cameras[beta].project(transform_points(T, q))
                    img = F.grid_sample(sources[:, s, beta], grid, padding_mode="border", align_corners=False)
                    src_ok = F.grid_sample(
                        source_mask[:, beta].to(img.dtype), grid, mode="nearest", align_corners=False
                    )
                    rec_a.append(img)
                    val_a.append(in_view & (src_ok > 0.5))
            recon.append(torch.stack(rec_a, 1))
            valid.append(torch.stack(val_a, 1))
        return torch.stack(recon, 1), torch.stack(valid, 1)

    def footprint_depth(
        self, poses: torch.Tensor, valid: torch.Tensor, lens: int, camera: CameraModel
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Sparse footprint depth D_bar of one lens (eq. dabar) through its current camera.

        Args:
            poses: ``(B, K, 3)`` robot poses within +-M_r steps in robot frame A; valid ``(B, K)``.
        """
        pts = footprint_points(poses, self.footprint)  # (B, 3, K * P)
        per_step = self.footprint.shape[0]
        keep = valid.repeat_interleave(per_step, dim=1).unsqueeze(1)  # (B, 1, K * P)
        T_r = (self.T_rf if lens == 0 else self.T_rb).unsqueeze(0).expand(poses.shape[0], 4, 4)
        pts = transform_points(T_r, pts)
        # Steps outside the sequence: put their points behind the lens, where projection rejects them.
        pts = torch.where(keep, pts, torch.tensor([0.0, 0.0, -1.0], device=pts.device).view(1, 3, 1))
        return sparse_depth(camera, pts, *self.lens_size)

    # ------------------------------------------------------------------ training
    def _augment(self, *groups: torch.Tensor) -> list[torch.Tensor]:
        """Colour-jitter the network inputs, one draw per sample shared by all its images.

        Each group is ``(B, ..., 3, h, w)``; the images of a sample are tiled side by side so kornia
        draws one set of parameters per sample.
        """
        if not self.training or self.augment_cfg.color_prob <= 0:
            return list(groups)
        b = groups[0].shape[0]
        flat = [g.reshape(b, -1, *g.shape[-3:]) for g in groups]
        counts = [f.shape[1] for f in flat]
        tiled = torch.cat([torch.cat(list(f.unbind(1)), dim=-1) for f in flat], dim=-1)
        out = self.color_aug(tiled)
        pieces = out.split(self.lens_size[1], dim=-1)
        result, start = [], 0
        for g, c in zip(groups, counts):
            result.append(torch.stack(pieces[start : start + c], 1).reshape(g.shape))
            start += c
        return result

    def real_losses(self, batch: dict[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """J_bimg, J_fcl, J_lbl, J_pose and J_sm on a batch of real sequence samples."""
        cfg = self.loss_cfg
        target, sources, mask = batch["target"], batch["sources"], batch["mask"]
        b, n = target.shape[:2]
        target_in, sources_in = self._augment(target, sources)
        features, disps = self.predict_depth(target_in.flatten(0, 1))
        cameras = self.predict_cameras(
            features[-1], b, batch.get("flipped"), intrinsics=batch.get("intrinsics")
        )
        n_src = sources.shape[1]
        if self.pose_source == "reference":
            T_AB = batch["T_ref"].to(target.dtype)
        else:
            T_AB = torch.stack(
                [
                    self.predict_pose(target_in, sources_in[:, s], batch["source_offsets"][:, s])
                    for s in range(n_src)
                ],
                1,
            )
        losses: dict[str, torch.Tensor] = {}
        zero = target.new_zeros(())
        j_bimg = j_lbl = j_fcl = j_sm = zero
        extras: dict[str, Any] = {"cameras": cameras, "disp": disps[0]}
        # Rays depend on the camera only: one evaluation per lens serves every scale.
        rays, in_view = [], []
        for a in range(n):
            r, v = cameras[a].rays(*self.lens_size)
            rays.append(r)
            in_view.append(v & mask[:, a])
        use_fcl = cfg.fcl and "footprint_poses" in batch
        if use_fcl:
            with torch.no_grad():  # D_bar: pixel positions through the current camera, values Z
                foot = [
                    self.footprint_depth(batch["footprint_poses"], batch["footprint_valid"], a, cameras[a])
                    for a in range(n)
                ]
            extras["footprint"] = [m for _, m in foot]
        identity = [None] * n  # auto-masking: the unwarped sources' errors, the same at every scale
        if cfg.image and cfg.automask:
            identity = [
                identity_errors(
                    sources[:, :, a], target[:, a], ssim_weight=cfg.ssim_weight, l1_weight=cfg.l1_weight
                )
                for a in range(n)
            ]
        for scale in cfg.scales:
            depth = self.depth_at_input_size(disps[scale]).view(b, n, 1, *self.lens_size)
            z = [self.z_depth(depth[:, a], rays[a]) for a in range(n)]
            points = [rays[a] * z[a] for a in range(n)]  # f_backproj, eq. (bproj)
            if cfg.image:
                level = (points, target, sources, mask, in_view, identity)
                if cfg.image_scales == "pyramid" and scale > 0:
                    level = self.pyramid_level(disps[scale], cameras, target, sources, mask)
                pts_s, target_s, sources_s, mask_s, view_s, identity_s = level
                recon, valid = self.reconstructions(pts_s, cameras, T_AB, sources_s, mask_s)
                for a in range(n):
                    loss_a, choice = blended_image_loss(
                        recon[:, a],
                        valid[:, a],
                        target_s[:, a],
                        view_s[a],
                        identity=identity_s[a],
                        ssim_weight=cfg.ssim_weight,
                        l1_weight=cfg.l1_weight,
                    )
                    j_bimg = j_bimg + loss_a / len(cfg.scales)
                    if scale == 0:
                        extras.setdefault("recon", recon)
                        extras.setdefault("choice", []).append(choice)
            if cfg.lbl:
                for a in range(n):
                    if cfg.lbl_camera_grad:
                        q = points[a]
                    else:
                        r_a = rays[a].detach()
                        q = r_a * self.z_depth(depth[:, a], r_a)
                    j_lbl = j_lbl + lower_boundary_loss(q, in_view[a], self.rig.h_cam) / len(cfg.scales)
            if use_fcl:
                for a, (gt, gt_mask) in enumerate(foot):
                    loss_a = footprint_consistency_loss(z[a], gt, gt_mask & in_view[a])  # D_bar is Z
                    j_fcl = j_fcl + loss_a / len(cfg.scales)
            if cfg.smooth:
                disp_s = disps[scale]
                img_s = F.interpolate(target.flatten(0, 1), disp_s.shape[-2:], mode="area")
                mask_s = F.interpolate(mask.flatten(0, 1).float(), disp_s.shape[-2:], mode="area") > 0.999
                j_sm = j_sm + smoothness_loss(disp_s, img_s, mask_s) / (2**scale) / len(cfg.scales)
        if cfg.image:
            losses["J_bimg"] = j_bimg
        if use_fcl:
            losses["J_fcl"] = j_fcl
        if cfg.lbl:
            losses["J_lbl"] = j_lbl
        if cfg.smooth:
            losses["J_sm"] = j_sm
        if cfg.pose and "T_ref" in batch and self.pose_source == "net":
            losses["J_pose"] = sum(pose_loss(T_AB[:, s], batch["T_ref"][:, s]) for s in range(n_src)) / n_src
        extras["T_AB"] = T_AB
        return losses, extras

    def pyramid_level(
        self,
        disp: torch.Tensor,
        cameras: list[CameraModel],
        target: torch.Tensor,
        sources: torch.Tensor,
        mask: torch.Tensor,
    ) -> tuple:
        """J_bimg's inputs at a coarser scale's own resolution (``loss.image_scales=pyramid``).

        Args:
            disp: ``(B * L, 1, h_s, w_s)`` the scale's disparity; target ``(B, L, 3, h, w)``, sources
                ``(B, S, L, 3, h, w)``, mask ``(B, L, 1, h, w)`` at the lens size.

        Returns:
            per lens points ``(B, 3, h_s, w_s)``, the images and mask area-downsampled to
            ``(h_s, w_s)``, per lens the scored pixels and the auto-masking identity errors (None
            without auto-masking).
        """
        cfg = self.loss_cfg
        b, n = target.shape[:2]
        size = tuple(disp.shape[-2:])

        def down(x: torch.Tensor) -> torch.Tensor:
            return F.interpolate(x.flatten(0, -4), size, mode="area").view(*x.shape[:-2], *size)

        target_s, sources_s = down(target), down(sources)
        mask_s = down(mask.to(target.dtype)) > 0.999
        depth = disp_to_depth(disp, self.min_depth, self.max_depth)[1].view(b, n, 1, *size)
        points, view = [], []
        for a in range(n):
            rays, valid = cameras[a].rays(*size)
            points.append(rays * self.z_depth(depth[:, a], rays))
            view.append(valid & mask_s[:, a])
        identity = [
            identity_errors(
                sources_s[:, :, a], target_s[:, a], ssim_weight=cfg.ssim_weight, l1_weight=cfg.l1_weight
            )
            if cfg.automask
            else None
            for a in range(n)
        ]
        return points, target_s, sources_s, mask_s, view, identity

    def sim_losses(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """J_depth on a batch of simulator pairs (summed over lenses, averaged over scales), on the
        network's depth: GT range (from the simulator's true camera) or GT Z."""
        cfg = self.loss_cfg
        key = "range" if self.depth_output == "range" else "depth"
        if key not in batch:
            raise ValueError(
                "batch.sim.range: J_depth with model.depth_output=range needs GT range, which the "
                "simulator-pairs loader derives from the dataset's camera.json (missing here); add the "
                "true camera or set model.depth_output=z"
            )
        image, gt, mask = batch["image"], batch[key], batch["mask"] & (batch[key] > 0)
        b, n = image.shape[:2]
        (image_in,) = self._augment(image)
        _, disps = self.predict_depth(image_in.flatten(0, 1))
        total = image.new_zeros(())
        for scale in cfg.scales:
            depth = self.depth_at_input_size(disps[scale]).view(b, n, 1, *self.lens_size)
            for a in range(n):
                total = total + alhashim_depth_loss(
                    depth[:, a],
                    gt[:, a],
                    mask[:, a],
                    min_depth=self.min_depth,
                    max_depth=self.max_depth,
                    l1_weight=cfg.depth_l1_weight,
                    grad_weight=cfg.depth_grad_weight,
                    ssim_weight=cfg.depth_ssim_weight,
                ) / len(cfg.scales)
        return {"J_depth": total}

    def objective(self, losses: dict[str, torch.Tensor]) -> torch.Tensor:
        """J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm."""
        cfg = self.loss_cfg
        weights = {
            "J_bimg": 1.0,
            "J_depth": cfg.lambda_depth,
            "J_fcl": cfg.lambda_floor,
            "J_lbl": cfg.lambda_floor,
            "J_pose": cfg.lambda_pose,
            "J_sm": cfg.lambda_smooth,
        }
        if not losses:
            raise ValueError("loss: every term is switched off (or no batch feeds the active terms)")
        return sum(weights[k] * v for k, v in losses.items())

    def training_step(self, batch: dict[str, dict[str, torch.Tensor]], batch_idx: int) -> torch.Tensor:
        # The step's random draws (colour augmentation, tie-breaking noise) come from generators seeded
        # by (seed, rank, step, batch): a run resumed from a checkpoint draws what the uninterrupted
        # run drew, whatever consumed the global RNG in between (README, "Checkpoints").
        seed = int(os.environ.get("PL_GLOBAL_SEED", 0))
        with seeded_rng(self.device, seed, self.global_rank, self.global_step, batch_idx):
            return self._training_step(batch, batch_idx)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["depth360_skipped_samples"] = self._skipped

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self._skipped = int(checkpoint.get("depth360_skipped_samples", 0))

    def _training_step(self, batch: dict[str, dict[str, torch.Tensor]], batch_idx: int) -> torch.Tensor:
        validate_batch(batch)
        cfg = self.loss_cfg
        losses: dict[str, torch.Tensor] = {}
        extras: dict[str, Any] = {}
        wants_real = cfg.image or cfg.fcl or cfg.lbl or cfg.pose or cfg.smooth
        if "real" in batch and wants_real:
            real, extras = self.real_losses(batch["real"])
            losses.update(real)
        if "sim" in batch and cfg.depth:
            losses.update(self.sim_losses(batch["sim"]))
        total = self.objective(losses)
        bs = next(iter(batch.values()))["mask"].shape[0]
        self.log_dict({f"train/{k}": v.detach() for k, v in losses.items()}, batch_size=bs)
        self.log("train/J", total.detach(), prog_bar=True, batch_size=bs)
        skipped = sum(int(part.get("skipped", torch.zeros(1)).sum()) for part in batch.values())
        if skipped:
            self._skipped += skipped
            self.log("data/skipped_samples", float(self._skipped), batch_size=bs)
        if self.log_images_every_n_steps and self.global_step % self.log_images_every_n_steps == 0 and extras:
            self.log_panels(batch, extras)
        return total

    def log_panels(self, batch: dict, extras: dict) -> None:
        """Image panels for the dashboard (implemented by the logging hooks; a no-op without W&B)."""
        from depth360.dashboard import log_training_panels

        log_training_panels(self, batch, extras)

    # ------------------------------------------------------------------ evaluation
    def predict_eval(
        self, images: torch.Tensor, intrinsics: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, list[CameraModel]]:
        """Z-depth ``(B, L, 1, h, w)`` and cameras of ``(B, L, 3, h, w)`` images (no augmentation)."""
        _, z, _, cameras = self.predict_eval_views(images, intrinsics)
        return z, cameras

    def predict_eval_views(
        self, images: torch.Tensor, intrinsics: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, list[CameraModel]]:
        """Range, Z-depth and ``range / Z`` ``(B, L, 1, h, w)`` and the cameras of ``(B, L, 3, h, w)``
        images: the network's depth (``depth_output``) seen through the predicted camera."""
        b, n = images.shape[:2]
        flat = images.flatten(0, 1)
        features, disps = self.predict_depth(flat)
        depth = disp_to_depth(disps[0], self.min_depth, self.max_depth)[1].view(b, n, 1, *self.lens_size)
        features_flip = None
        if self.camera_cfg.model == "learned" and self.camera_cfg.flip_average_at_eval:
            features_flip = self.depth_encoder(torch.flip(flat, dims=[-1]))[-1]
        cameras = self.predict_cameras(features[-1], b, None, features_flip, intrinsics)
        # |ray| with Z = 1 is range / Z (1 / cos of the ray angle)
        per_z = torch.stack(
            [torch.linalg.vector_norm(c.rays(*self.lens_size)[0], dim=1, keepdim=True) for c in cameras], 1
        )
        if self.depth_output == "range":
            return depth, depth / per_z, per_z, cameras
        return depth * per_z, depth, per_z, cameras

    def _make_metrics(
        self, names: list[str], kinds: list[str] | None = None, stage: str = "val"
    ) -> nn.ModuleDict:
        """One metric group per evaluation set; ``kinds[i] == "pose"`` makes an ATE group."""
        e = self.eval_cfg
        metrics = nn.ModuleDict()
        for i, name in enumerate(names):
            group = nn.ModuleDict()
            if kinds and kinds[i] == "pose":
                group["ate"] = ATEMetric()
                metrics[name] = group
                continue
            views = EVAL_VIEWS + (REFERENCE_VIEWS if e.reference_rows and stage == "test" else ())
            for view in views:
                for ms in e.median_scaling:
                    group[f"{view}__{'ms' if ms else 'raw'}"] = DepthMetrics(
                        median_scaling=ms, min_depth=e.min_depth, max_depth=e.max_depth
                    )
            if self.camera_cfg.model in ("learned", "known"):
                group["camera"] = MeanCamera(self.n_lenses, self.camera_cfg.n_segments)
            metrics[name] = group
        return metrics.to(self.device)

    def on_validation_start(self) -> None:
        dm = self.trainer.datamodule
        names = dm.val_names() if dm is not None else ["sim"]
        kinds = dm.val_kinds() if dm is not None and hasattr(dm, "val_kinds") else None
        self.val_metrics = self._make_metrics(names, kinds)
        self._val_names = names

    def on_test_start(self) -> None:
        dm = self.trainer.datamodule
        self._test_names = dm.test_names() if dm is not None else ["sim"]
        kinds = dm.test_kinds() if dm is not None and hasattr(dm, "test_kinds") else None
        self.test_metrics = self._make_metrics(self._test_names, kinds, "test")
        cams = dm.test_cameras() if dm is not None else [None] * len(self._test_names)
        self._test_lenses = [_lenses_from_camera_json(c, self.n_lenses) for c in cams]

    def snippet_positions(self, snippet: torch.Tensor) -> torch.Tensor:
        """Camera positions of a frame snippet, chained from consecutive pose predictions.

        Args:
            snippet: ``(B, F, L, 3, h, w)`` consecutive frames.

        Returns:
            ``(B, F, 3)`` positions of each frame's (front) camera in the first frame's camera frame.
        """
        pose = torch.eye(4, device=snippet.device).expand(snippet.shape[0], 4, 4)
        xyz = [pose[:, :3, 3]]
        forward = torch.ones(snippet.shape[0], device=snippet.device)
        for k in range(1, snippet.shape[1]):
            T = self.predict_pose(snippet[:, k - 1], snippet[:, k], forward)  # points k-1 -> k
            pose = pose @ invert_transform(T)  # camera k in frame 0
            xyz.append(pose[:, :3, 3])
        return torch.stack(xyz, 1)

    def _eval_step(self, batch: dict, group: nn.ModuleDict) -> None:
        if "snippet" in batch:  # pose evaluation (KITTI odometry): ATE over frame snippets
            gt = batch["gt_poses"]  # (B, F, 4, 4) camera-to-world
            local = invert_transform(gt[:, 0]).unsqueeze(1) @ gt
            group["ate"].update(self.snippet_positions(batch["snippet"]), local[..., :3, 3])
            return
        images = batch["image"] if "image" in batch else batch["target"]
        pred_range, pred_z, pred_per_z, cameras = self.predict_eval_views(images, batch.get("intrinsics"))
        gt_z, mask = batch["depth"], batch["mask"] & (batch["depth"] > 0)
        if "eval_mask" in batch:  # e.g. KITTI's Garg crop
            mask = mask & batch["eval_mask"]
        if gt_z.shape[-2:] != pred_z.shape[-2:]:  # evaluate at the GT's resolution (KITTI: full size)
            b, n = pred_z.shape[:2]
            size = gt_z.shape[-2:]

            def up(x: torch.Tensor, inverse: bool) -> torch.Tensor:
                x = x.flatten(0, 1)
                x = 1.0 / x if inverse else x  # depth is resampled as disparity (monodepth2)
                x = F.interpolate(x, size, mode="bilinear", align_corners=False)
                return (1.0 / x if inverse else x).view(b, n, 1, *size)

            pred_per_z = up(pred_per_z, False)
            pred_z = up(pred_z, True)
            pred_range = pred_z * pred_per_z
        gt_range = batch.get("range")
        floor = batch.get("floor")
        b = pred_z.shape[0]
        views: dict[str, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}  # view -> pred, gt, mask
        geometry = self._gt_geometry(gt_z, gt_range, mask)
        if gt_range is not None:
            # The headline on fisheye data is range; Z is reported beside it near the axis only.
            range_mask, _, near_axis = geometry
            views["main"] = (pred_range, gt_range, range_mask)
            views["z80"] = (pred_z, gt_z, near_axis)
            views["z"] = (pred_z, gt_z, mask)
        else:
            views["main"] = (pred_z, gt_z, mask)
        if floor is not None:
            pred, gt, m = views["main"]
            views["floor"] = (pred, gt, m & floor)
        if any(k.startswith("oracle") for k in group):
            views.update(self._reference_views(gt_z, gt_range, geometry))
        for tag, metric in group.items():
            view = tag.split("__")[0]
            if view in views:
                pred, gt, m = views[view]
                metric.update(pred.reshape(b, -1), gt.reshape(b, -1), m.reshape(b, -1))
        if "camera" in group:
            group["camera"].update(cameras)

    def _gt_geometry(
        self, gt_z: torch.Tensor, gt_range: torch.Tensor | None, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Valid GT pixels, ``cos`` of each GT ray (Z / range; 1 without GT range) and the pixels within
        ``z_max_angle_deg`` of the axis (None without GT range)."""
        if gt_range is None:
            return mask, torch.ones_like(gt_z), None
        valid = mask & (gt_range > 0)
        cos_gt = torch.where(valid, gt_z / gt_range.clamp_min(1e-12), torch.zeros_like(gt_z))
        return valid, cos_gt, valid & (cos_gt >= math.cos(math.radians(self.eval_cfg.z_max_angle_deg)))

    def _reference_views(
        self,
        gt_z: torch.Tensor,
        gt_range: torch.Tensor | None,
        geometry: tuple[torch.Tensor, torch.Tensor, torch.Tensor | None],
    ) -> dict[str, tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
        """The reference rows of every table, through the same metric path as the model's:

        * ``oracle``: the GT in the network's output (``depth_output``), clamped to the network's
          ``[min_depth, max_depth]``, seen through the true lens - what a perfect network can score;
        * ``constant``: each image's median GT (network output) everywhere, through the true lens.

        Each gives the ``main`` view (range where GT range exists, else Z) and ``z80``.
        """
        b = gt_z.shape[0]
        valid, cos_gt, near_axis = geometry
        native = gt_range if (self.depth_output == "range" and gt_range is not None) else gt_z
        flat, flat_mask = native.reshape(b, -1), valid.reshape(b, -1)
        median = masked_median(flat.double(), flat_mask).to(native.dtype).view(b, *[1] * (native.dim() - 1))
        out = {}
        for name, pred in (
            ("oracle", native.clamp(self.min_depth, self.max_depth)),
            ("constant", median.expand_as(native).clamp(self.min_depth, self.max_depth)),
        ):
            if native is gt_z:  # Z output: range = Z / cos
                p_z, p_range = pred, pred / cos_gt.clamp_min(1e-12)
            else:  # range output: Z = range * cos
                p_range, p_z = pred, pred * cos_gt
            if gt_range is not None:
                out[name] = (p_range, gt_range, valid)
                out[f"{name}_z80"] = (p_z, gt_z, near_axis)
            else:
                out[name] = (p_z, gt_z, valid)
        return out

    def validation_step(self, batch: dict, batch_idx: int, dataloader_idx: int = 0) -> None:
        self._eval_step(batch, self.val_metrics[self._val_names[dataloader_idx]])

    def test_step(self, batch: dict, batch_idx: int, dataloader_idx: int = 0) -> None:
        self._eval_step(batch, self.test_metrics[self._test_names[dataloader_idx]])

    def _log_metrics(
        self, stage: str, metrics: nn.ModuleDict, lenses: list | None = None
    ) -> dict[str, float]:
        out: dict[str, float] = {}
        for i, (name, group) in enumerate(metrics.items()):
            for tag, metric in group.items():
                if tag == "camera":
                    continue
                if tag == "ate":
                    for k, v in metric.compute().items():
                        out[f"{stage}/{name}/{k}"] = float(v)
                    metric.reset()
                    continue
                if float(metric.count) == 0 and not torch.distributed.is_initialized():
                    continue
                values = metric.compute()
                view, kind = tag.split("__")
                prefix = f"{stage}/{name}" + ("" if view == "main" else "/" + view.replace("_", "/"))
                suffix = "_ms" if kind == "ms" else ""
                for k, v in values.items():
                    out[f"{prefix}/{k}{suffix}"] = float(v)
                metric.reset()
            if "camera" in group:
                cams = group["camera"].compute()
                group["camera"].reset()
                true = lenses[i] if lenses else None
                if true:
                    for lens_name, cam, lens in zip(LENS_NAMES, cams, true):
                        size = self.eval_cfg.camera_error_size
                        for k, v in camera_errors(cam, lens, size).items():
                            out[f"{stage}/{name}/camera/{lens_name}/{k}"] = v
        if out:
            self.log_dict(out, sync_dist=False)
        return out

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val", self.val_metrics)

    def on_test_epoch_end(self) -> None:
        self.test_results = self._log_metrics("test", self.test_metrics, self._test_lenses)

    # ------------------------------------------------------------------ optimisation
    def configure_optimizers(self):
        cfg = self.optim_cfg
        camera = list(self.camera_head.parameters()) if self.camera_head is not None else []
        camera_ids = {id(p) for p in camera}
        groups = [{"params": [p for p in self.parameters() if id(p) not in camera_ids], "name": "networks"}]
        if camera:
            groups.append({"params": camera, "lr": cfg.lr * cfg.camera_lr_scale, "name": "camera"})
        # The fused kernel is exact Adam, one pass over the parameters instead of several.
        opt = torch.optim.Adam(groups, lr=cfg.lr, weight_decay=cfg.weight_decay, fused=True)
        if cfg.step_size is None:
            return opt
        sched = torch.optim.lr_scheduler.StepLR(opt, step_size=cfg.step_size, gamma=cfg.gamma)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}

    def on_train_end(self) -> None:
        if self._skipped:
            print(f"[depth360] skipped {self._skipped} bad samples during training (on_error=skip)")


# ---------------------------------------------------------------------------------------- helpers
def validate_batch(batch: Mapping[str, Any], prefix: str = "batch") -> None:
    """NaN/inf anywhere in a batch is an error naming the field (before it poisons the weights)."""
    for key, value in batch.items():
        name = f"{prefix}.{key}"
        if isinstance(value, Mapping):
            validate_batch(value, name)
        elif isinstance(value, torch.Tensor) and value.is_floating_point():
            check_finite(name, value)


def _lenses_from_camera_json(data: dict | None, n_lenses: int) -> list[Lens] | None:
    if not data or "lenses" not in data:
        return None
    names = LENS_NAMES[:n_lenses] if n_lenses == 2 else tuple(data["lenses"])[:1]
    try:
        return [Lens.from_dict(data["lenses"][n]["lens"]) for n in names]
    except (KeyError, TypeError, ValueError):
        return None


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


__all__ = [
    "AugmentConfig",
    "CameraConfig",
    "Depth360Module",
    "EvalConfig",
    "LossConfig",
    "OptimConfig",
    "count_parameters",
    "validate_batch",
]
