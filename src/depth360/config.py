"""The config dataclasses of :class:`~depth360.module.Depth360Module` (``camera``, ``loss``, ``optim``,
``augment``, ``evaluation``) and the names every part of the model shares (lenses, metric views).

Each dataclass checks its values in ``__post_init__``; :func:`from_mapping` builds one from a plain
mapping (the Hydra config's group) and rejects unknown keys by name.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


# ---------------------------------------------------------------------------------------- configs
def from_mapping(cls, data: Mapping | None, where: str):
    """Build a config dataclass, rejecting unknown keys by name."""
    data = dict(data or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(names)}")
    return cls(**data)


#: The values of ``camera.model``; the ``learned*`` ones are trained with the networks.
CAMERA_MODELS = (
    "learned",
    "learned_global",
    "learned_ucm",
    "learned_eucm",
    "learned_ds",
    "known",
    "half_sphere",
    "pinhole",
)


@dataclass
class CameraConfig:
    """Which camera model the warps use.

    ``model``: ``learned`` (the paper's axisymmetric model predicted by f_cam per image),
    ``learned_global`` (the axisymmetric model as learnable parameters per lens, no head),
    ``learned_ucm`` / ``learned_eucm`` / ``learned_ds`` (parametric fisheye models with learnable
    intrinsics per lens: unified, extended unified and double sphere, as in TRI's vidar),
    ``known`` (axisymmetric from calibrated lenses, the "known" rows: equal-interval b, fixed h, r, o),
    ``half_sphere`` (the monodepth2 baseline's model, eqs. XY_app/xy_app), ``pinhole`` (fixed K).
    """

    model: str = "learned"
    #: ``learned`` head and mirrored training samples: ``image`` (the paper: the head sees the mirrored
    #: image and its prediction is used as it is) or ``mirror_o`` (the head's o_x is mirrored for a
    #: mirrored sample, so it always predicts the lens's own camera; a per-image head cannot tell a
    #: mirrored image from an unmirrored one, and an off-centre o_x averages to 0 under ``image``).
    #: Learnable global cameras always mirror their principal point, as fixed cameras do.
    flip_mode: str = "image"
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
        if self.model not in CAMERA_MODELS:
            raise ValueError(f"camera.model: expected one of {', '.join(CAMERA_MODELS)}, got {self.model!r}")
        if self.flip_mode not in ("image", "mirror_o"):
            raise ValueError(f"camera.flip_mode: expected 'image' or 'mirror_o', got {self.flip_mode!r}")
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
    """Weights and switches of J (paper values by default, docs/design.md §1, §4)."""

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
    #: Recompute each scale's reconstructions and photometric errors in the backward pass instead of
    #: keeping them (activation checkpointing, losses.checkpointed_image_loss): the same values and
    #: gradients, a lower peak memory for some more time per step (docs/performance.md).
    checkpoint: bool = False
    #: Let J_lbl's gradient reach the camera (the paper: J_lbl is a function of the point cloud, so of
    #: depth and camera). False bounds the depth only; on the simulator that did not keep the learned
    #: lens closer to the truth and cost depth accuracy (README, "Design decisions").
    lbl_camera_grad: bool = True
    #: Let J_fcl's gradient reach the camera through the rays that turn the predicted range into Z at
    #: the footprint pixels (D_bar is rasterised through the current camera without gradient). With the
    #: depth held fixed this path walks the lens off; in joint training stopping it was worse on the
    #: simulator (docs/lens.md, "Rung e"), so the paper's form stays the default.
    fcl_camera_grad: bool = True
    #: J_fcl's target at the footprint pixels: ``raster`` (the paper: D_bar, the Z of the footprint
    #: points rasterised through the current camera, without gradient) or ``ray`` (the Z at which each
    #: footprint pixel's ray meets the floor plane, geometry.floor_z: the same values without the
    #: rasterisation's pixel snapping, and a function of the lens, so a lens that tilts the floor's
    #: rays pays for it). The footprint mask M_f is the rasterised one either way.
    fcl_target: str = "raster"
    footprint_diameter: float = 0.5
    footprint_points: int = 1400
    depth_l1_weight: float = 0.1  # Alhashim et al.'s weights
    depth_grad_weight: float = 1.0
    depth_ssim_weight: float = 1.0

    def term_weights(self) -> dict[str, float]:
        """The weight of each term of J (eq. jall)."""
        return {
            "J_bimg": 1.0,
            "J_depth": self.lambda_depth,
            "J_fcl": self.lambda_floor,
            "J_lbl": self.lambda_floor,
            "J_pose": self.lambda_pose,
            "J_sm": self.lambda_smooth,
        }

    def depth_weights(self) -> dict[str, float]:
        """The weights of J_depth's parts (:func:`depth360.losses.alhashim_depth_loss`)."""
        return {
            "l1_weight": self.depth_l1_weight,
            "grad_weight": self.depth_grad_weight,
            "ssim_weight": self.depth_ssim_weight,
        }

    def __post_init__(self) -> None:
        self.scales = tuple(int(s) for s in self.scales)
        if not self.scales or min(self.scales) < 0 or max(self.scales) > 3:
            raise ValueError(f"loss.scales: expected a non-empty subset of 0..3, got {self.scales}")
        if self.fcl_target not in ("raster", "ray"):
            raise ValueError(f"loss.fcl_target: expected 'raster' or 'ray', got {self.fcl_target!r}")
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
    #: and pose networks find their feet (0 = train it from the start, as the paper). A held camera has
    #: no gradient at the optimizer step (not a zero one), so Adam's state for it starts when it is
    #: released: Adam counts zero-gradient steps in its bias correction, and after a hold of 300 steps
    #: its first 50 would move every camera weight 1.6-3.4 times the rate (up to 6 times after 1800).
    #: A per-image head at rung d's rate collapsed within 3 steps of such a release (docs/lens.md).
    camera_warmup_steps: int = 0
    #: Steps at the start during which only the pose net trains, on J_pose alone (no depth is
    #: computed): from random init it needs a few hundred steps to read ego-motion from the images,
    #: and until then its poses mislead J_bimg (docs/ladder.md, rung b). 0 = the paper.
    pose_warmup_steps: int = 0
    #: After the pose warm-up, hold the pose net (its poses computed without gradient): on data whose
    #: velocities are exact (the simulator) J_pose has taught it the motion already, and the joint
    #: steps skip its backward pass (a fifth of rung b's step; docs/ladder.md). False = the paper.
    pose_frozen_after_warmup: bool = False
    #: ``[start, end]``: from training step ``start`` the rate falls along a half cosine to
    #: ``decay_final`` times itself at step ``end``, and stays there. At a constant rate the jointly
    #: learned lens wanders a few tenths of a degree around its optimum (0.86 -> 1.03 -> 1.18 deg over
    #: the last 1000 steps of one seed of rung e, docs/lens.md); annealing lets it settle. The rate is
    #: a pure function of the step, with no scheduler state: a run forked from a checkpoint taken
    #: before ``start`` is the run trained straight through. None = a constant rate (the paper).
    decay_steps: tuple[int, int] | None = None
    decay_final: float = 0.0
    #: Anneal only the camera's rate (the networks' stays at ``lr``).
    decay_camera_only: bool = False

    def __post_init__(self) -> None:
        if self.decay_steps is not None:
            steps = tuple(self.decay_steps)
            if len(steps) != 2 or not all(isinstance(s, int) for s in steps) or not 0 <= steps[0] < steps[1]:
                raise ValueError(
                    f"model.optim.decay_steps: expected [start, end] training steps with 0 <= start < end, "
                    f"got {list(steps)}"
                )
            if self.step_size is not None:
                raise ValueError(
                    "model.optim.decay_steps and model.optim.step_size are two schedules for one rate; "
                    "set one of them (step_size=null)"
                )
            self.decay_steps = steps
        if not 0.0 <= self.decay_final <= 1.0:
            raise ValueError(f"model.optim.decay_final: expected a factor in [0, 1], got {self.decay_final}")
        if self.pose_frozen_after_warmup and self.pose_warmup_steps <= 0:
            raise ValueError(
                "model.optim.pose_frozen_after_warmup: the pose net would never train; set "
                "model.optim.pose_warmup_steps > 0 or pose_frozen_after_warmup=false"
            )

    def pose_frozen(self, step: int) -> bool:
        """Whether the pose net is held at training step ``step`` (``pose_frozen_after_warmup``)."""
        return self.pose_frozen_after_warmup and step >= self.pose_warmup_steps

    def rate_factor(self, step: int) -> float:
        """The factor on the rate at training step ``step`` (``decay_steps``; 1 before the decay)."""
        if self.decay_steps is None or step <= self.decay_steps[0]:
            return 1.0
        start, end = self.decay_steps
        t = min(1.0, (step - start) / (end - start))
        return self.decay_final + (1.0 - self.decay_final) * 0.5 * (1.0 + math.cos(math.pi * t))

    def set_rates(self, optimizer, step: int) -> None:
        """Set each group's rate of :meth:`make_optimizer`'s optimizer for training step ``step``: the
        configured rate times :meth:`rate_factor`. Untouched without ``decay_steps``, so a StepLR
        schedule or a resumed checkpoint's rates stand."""
        if self.decay_steps is None:
            return
        factor = self.rate_factor(step)
        for group in optimizer.param_groups:
            camera = group.get("name") == "camera"
            group["lr"] = self.base_rate(camera) * (factor if camera or not self.decay_camera_only else 1.0)

    def base_rate(self, camera: bool) -> float:
        """The configured rate of the camera's group or the networks'."""
        return self.lr * (self.camera_lr_scale if camera else 1.0)

    def camera_held(self, step: int) -> bool:
        """Whether the learned camera is held at training step ``step`` (``camera_warmup_steps``)."""
        return step < self.camera_warmup_steps

    def make_optimizer(self, parameters: Iterable, camera: Iterable):
        """Adam over ``parameters`` with the camera's in a group of their own (``camera_lr_scale``), and
        the StepLR schedule when ``step_size`` is set (Lightning's ``configure_optimizers`` value)."""
        import torch

        camera = list(camera)
        camera_ids = {id(p) for p in camera}
        groups = [{"params": [p for p in parameters if id(p) not in camera_ids], "name": "networks"}]
        if camera:
            groups.append({"params": camera, "lr": self.base_rate(True), "name": "camera"})
        # The fused kernel is exact Adam, one pass over the parameters instead of several.
        opt = torch.optim.Adam(groups, lr=self.lr, weight_decay=self.weight_decay, fused=True)
        if self.step_size is None:
            return opt
        sched = torch.optim.lr_scheduler.StepLR(opt, step_size=self.step_size, gamma=self.gamma)
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": "epoch"}}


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


def check_model_args(
    lens_size,
    n_lenses,
    depth_output,
    pose_input,
    pose_source,
    min_depth,
    max_depth,
    init_depth,
    pose_input_scale=1.0,
) -> tuple[int, int]:
    """Check the module's scalar arguments by name; returns ``lens_size`` as ints."""
    if n_lenses not in (1, 2):
        raise ValueError(f"n_lenses: expected 1 or 2, got {n_lenses}")
    if pose_input not in ("spherical", "front", "panorama"):
        raise ValueError(f"model.pose_input: expected 'spherical', 'front' or 'panorama', got {pose_input!r}")
    if pose_input == "panorama" and n_lenses != 2:
        raise ValueError(
            f"model.pose_input=panorama: needs the two lenses of a 360 rig, got n_lenses={n_lenses}"
        )
    if not 0 < pose_input_scale <= 1:
        raise ValueError(f"model.pose_input_scale: expected a factor in (0, 1], got {pose_input_scale}")
    size = (int(lens_size[0]), int(lens_size[1]))
    if size[0] % 32 or size[1] % 32 or min(size) < 64:
        # The decoder's reflection padding needs >= 2 pixels at the encoder's stride 32.
        raise ValueError(f"lens_size: expected multiples of 32 and >= 64, got {size}")
    if depth_output not in ("range", "z"):
        raise ValueError(f"model.depth_output: expected 'range' or 'z', got {depth_output!r}")
    if pose_source not in ("net", "reference"):
        raise ValueError(f"model.pose_source: expected 'net' or 'reference', got {pose_source!r}")
    if init_depth is not None and not float(min_depth) < float(init_depth) < float(max_depth):
        raise ValueError(
            f"model.init_depth: expected a depth inside (min_depth, max_depth) = "
            f"({float(min_depth)}, {float(max_depth)}), got {init_depth}"
        )
    return size


def check_terms(loss: LossConfig, optim: OptimConfig, pose_source: str, n_lenses: int) -> None:
    """Check that the switched-on terms of J fit the model; a single camera turns blending off
    (nothing to blend with)."""
    if loss.blending and n_lenses == 1:
        loss.blending = False
    if pose_source == "reference" and loss.pose:
        raise ValueError(
            "loss.pose: J_pose trains f_pose, but model.pose_source=reference takes the pose from "
            "the data; set loss.pose=false (or model.pose_source=net)"
        )
    if optim.pose_warmup_steps and not (loss.pose and pose_source == "net"):
        raise ValueError(
            "model.optim.pose_warmup_steps: the warm-up trains f_pose on J_pose; it needs loss.pose=true "
            "and model.pose_source=net"
        )
    if optim.pose_warmup_steps < 0 or optim.camera_warmup_steps < 0:
        raise ValueError("model.optim.{pose,camera}_warmup_steps: expected >= 0")
