"""The Depth360 LightningModule: depth, pose and camera networks and the full objective J.

    J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm          (eq. jall)

The training step reads like the paper (Fig. 2):

1. depth of frame A's lens images (``f_depth``) and the camera of each lens (``f_cam``),
2. the pose T_AB between A^f and each source B^f (``f_pose``),
3. one function per loss term (:mod:`depth360.losses`), weighted and switched by config; J_bimg's
   (:func:`~depth360.losses.image_loss`, one call per scale) builds the warps of eq. (trans).

The cameras come from a provider (:mod:`depth360.cameras.providers`), the evaluation from
:mod:`depth360.evaluation`, the configs from :mod:`depth360.config`: every ablation of Table I is a
config (switches in ``LossConfig``, the camera model in ``CameraConfig``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn

from depth360.augment import ColourAugment
from depth360.cameras import CameraModel, Lens
from depth360.cameras.providers import CameraProvider, camera_provider
from depth360.checkpointing import rename_legacy_keys
from depth360.config import (
    AugmentConfig,
    CameraConfig,
    EvalConfig,
    LossConfig,
    OptimConfig,
    check_model_args,
    check_terms,
    from_mapping,
)
from depth360.contracts import EvalSet, RealBatch, SimBatch, TrainBatch
from depth360.evaluation import EvaluationHooks
from depth360.geometry import CameraRig, footprint_disc, footprint_target
from depth360.losses import (
    alhashim_depth_loss,
    checkpointed_image_loss,
    footprint_consistency_loss,
    identity_entries,
    image_loss,
    lower_boundary_loss,
    pose_loss,
    pyramid_level,
    reconstructions,
    smoothness_loss,
)
from depth360.nets import DepthDecoder, PoseNet, ResnetEncoder, depth_to_disp, disp_to_depth
from depth360.nets.pose import PANORAMA_CAMERA_ERROR, ordered_pose, pose_input_view
from depth360.utils.checks import validate_batch
from depth360.utils.rng import seeded_rng


# ---------------------------------------------------------------------------------------- module
class Depth360Module(EvaluationHooks, L.LightningModule):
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
        pose_input: ``spherical`` (the lenses side by side), ``front``, ``panorama`` (equirectangular).
        pose_input_scale: the pose net sees its images area-resized by this factor (1 = the paper;
            ego-motion needs less resolution than depth, and the pose net's cost falls with its square).
        pose_source: ``net`` (f_pose, the paper) or ``reference``: T_AB taken from the batch's
            reference motion (integrated velocities; exact on the simulator), for experiments that
            learn depth with the pose given (the self-supervision ladder's first rung).
        channels_last: the networks' convolutions on NHWC tensors (same values, faster on CPU and GPU).
        checkpoint_pose: recompute f_pose's activations in backward instead of keeping them (memory).
        rig, camera, loss, optim, augment, evaluation: see the config dataclasses.
        log_images_every_n_steps: the default period of the dashboard panels (a callback:
            :class:`depth360.dashboard.DashboardPanels`); the module itself draws nothing.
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
        channels_last: bool = True,
        checkpoint_pose: bool = False,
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
        args = (depth_output, pose_input, pose_source, min_depth, max_depth, init_depth, pose_input_scale)
        self.lens_size = check_model_args(lens_size, n_lenses, *args)
        self.n_lenses = n_lenses
        self.min_depth, self.max_depth = float(min_depth), float(max_depth)
        self.depth_output, self.pose_source = depth_output, pose_source
        self.pose_input, self.pose_input_scale = pose_input, float(pose_input_scale)
        self.rig = CameraRig(**dict(rig or {}))
        self.camera_cfg: CameraConfig = from_mapping(CameraConfig, camera, "camera")
        self.loss_cfg: LossConfig = from_mapping(LossConfig, loss, "loss")
        self.optim_cfg: OptimConfig = from_mapping(OptimConfig, optim, "optim")
        self.augment_cfg: AugmentConfig = from_mapping(AugmentConfig, augment, "augment")
        self.eval_cfg: EvalConfig = from_mapping(EvalConfig, evaluation, "evaluation")
        check_terms(self.loss_cfg, self.optim_cfg, pose_source, n_lenses)

        # Networks (monodepth2's structure; f_cam on the depth encoder's last features).
        self.depth_encoder = ResnetEncoder(num_layers, 1, depth_weights, channels_last)
        self.depth_decoder = DepthDecoder(self.depth_encoder.num_ch_enc, channels_last=channels_last)
        if init_depth is not None:
            self.depth_decoder.init_output(
                float(depth_to_disp(torch.tensor(float(init_depth)), self.min_depth, self.max_depth))
            )
        # Only networks the objective trains (DDP rejects parameters without gradients).
        learn_pose = (self.loss_cfg.image or self.loss_cfg.pose) and pose_source == "net"
        self.pose_net = (
            PoseNet(num_layers, pose_weights, channels_last, checkpoint_pose) if learn_pose else None
        )
        # The camera of each lens (learned head, known lens, half-sphere or pinhole), buffers its own.
        self.camera: CameraProvider = camera_provider(self.camera_cfg, n_lenses, self.lens_size)
        if pose_input == "panorama" and self.camera.uses_features:
            raise ValueError(PANORAMA_CAMERA_ERROR.format(self.camera_cfg.model))
        self.register_buffer("T_fb", self.rig.T_fb(), persistent=False)
        self.register_buffer("T_rf", self.rig.T_rf(), persistent=False)
        self.register_buffer("T_rb", self.rig.T_rb(), persistent=False)
        disc = footprint_disc(self.loss_cfg.footprint_diameter, self.loss_cfg.footprint_points)
        self.register_buffer("footprint", disc, persistent=False)
        self.color_aug = ColourAugment(self.augment_cfg, self.lens_size[1])
        self.val_metrics = nn.ModuleDict()
        self.test_metrics = nn.ModuleDict()
        self._val_sets: list[EvalSet] = []
        self._test_sets: list[EvalSet] = []
        self._test_lenses: list[list[Lens] | None] = []
        #: The metrics of the last test (``test/<set>[/<view>]/<metric>[_ms]``); see evaluation.run_test.
        self.test_results: dict[str, float] = {}
        self._skipped = 0
        self._register_load_state_dict_pre_hook(rename_legacy_keys)

    # ------------------------------------------------------------------ cameras and networks
    def predict_cameras(
        self,
        features: torch.Tensor | None,
        batch: int,
        flipped: torch.Tensor | None = None,
        features_flip: torch.Tensor | None = None,
        intrinsics: torch.Tensor | None = None,
    ) -> list[CameraModel]:
        """One camera batch per lens from :attr:`camera` (see :class:`CameraProvider` for the
        arguments); the learned camera is frozen during ``optim.camera_warmup_steps``."""
        frozen = self.training and self._trainer is not None and self.optim_cfg.camera_held(self.global_step)
        return self.camera(features, batch, flipped, features_flip, intrinsics, frozen=frozen)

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
        """The network's depth ``(B, 1, h, w)`` as Z along rays ``(B, 3, h, w)`` at Z = 1 (range / |ray|)."""
        if self.depth_output == "z":
            return depth
        return depth / torch.linalg.vector_norm(rays, dim=1, keepdim=True)

    def predict_pose(self, target: torch.Tensor, source: torch.Tensor, offset: torch.Tensor, cameras=None):
        """T_AB (A^f -> B^f points) for ``(B, L, 3, h, w)`` images and the source ``offset (B,)``."""
        return self.predict_poses(target, source.unsqueeze(1), offset.unsqueeze(1), cameras)[:, 0]

    def predict_poses(self, target, sources, offsets, cameras=None, flipped=None) -> torch.Tensor:
        """T_AB ``(B, S, 4, 4)`` of a target ``(B, L, 3, h, w)`` and its sources ``(B, S, L, 3, h, w)``
        (:func:`~depth360.nets.pose.ordered_pose`); a panorama input reads the frames through ``cameras``
        (default: the provider's for ``flipped`` samples, which needs no image features)."""
        if self.pose_net is None:
            raise RuntimeError("predict_pose: no pose network here (loss.image and loss.pose off)")
        if self.pose_input == "panorama" and not cameras:
            cameras = self.predict_cameras(None, target.shape[0], flipped)
        view = pose_input_view(self.pose_input, self.pose_input_scale, cameras, self.T_fb[:3, :3])
        t, net = view(target), self.pose_net  # the target's view once for every source
        poses = [ordered_pose(net, t, view(sources[:, s]), offsets[:, s]) for s in range(sources.shape[1])]
        return torch.stack(poses, 1)

    def pose_warmup_losses(self, batch: RealBatch) -> dict[str, torch.Tensor]:
        """J_pose alone, the pose net on the real pairs (``optim.pose_warmup_steps``): it learns to read
        ego-motion from the images before its poses drive J_bimg, and no depth is computed."""
        target_in, sources_in = self.color_aug(batch["target"], batch["sources"])
        T_AB = self.predict_poses(target_in, sources_in, batch["source_offsets"], None, batch.get("flipped"))
        return {"J_pose": pose_loss(T_AB.flatten(0, 1), batch["T_ref"].flatten(0, 1))}

    # ------------------------------------------------------------------ the warps (eq. trans)
    def lens_transform(self, lens: int) -> torch.Tensor:
        """``(4, 4)``: front lens frame -> frame of ``lens`` (T_fb for the back lens)."""
        return self.T_fb if lens == 1 else torch.eye(4, device=self.device, dtype=self.T_fb.dtype)

    def source_lenses(self, target_lens: int) -> list[int]:
        """Lenses of B that reconstruct lens ``target_lens`` of A: both with blending, else the same."""
        return list(range(self.n_lenses)) if self.loss_cfg.blending else [target_lens]

    def _warp_args(self) -> dict[str, list]:
        lenses = range(self.n_lenses)
        return {
            "lens_transforms": [self.lens_transform(a) for a in lenses],
            "source_lenses": [self.source_lenses(a) for a in lenses],
        }

    def _image_args(self) -> dict[str, Any]:
        c = self.loss_cfg
        return {
            "automask": c.automask,
            "ssim_weight": c.ssim_weight,
            "l1_weight": c.l1_weight,
            **self._warp_args(),
        }

    def reconstructions(
        self,
        points: list[torch.Tensor],
        cameras: list[CameraModel],
        T_AB: torch.Tensor,
        sources: torch.Tensor,
        source_mask: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The reconstructions of every target lens with this module's rig and blending
        (:func:`depth360.losses.reconstructions`): recon ``(B, L, R, 3, h, w)``, valid
        ``(B, L, R, 1, h, w)``."""
        return reconstructions(points, cameras, T_AB, sources, source_mask, **self._warp_args())

    def footprint_depth(
        self, poses: torch.Tensor, valid: torch.Tensor, lens: int, camera: CameraModel, rays=None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """J_fcl's target of one lens (geometry.footprint_target): D_bar through its current camera, its
        values from the lens's ``rays`` where ``loss.fcl_target=ray``."""
        T_r, rays = self.T_rf if lens == 0 else self.T_rb, rays if self.loss_cfg.fcl_target == "ray" else None
        return footprint_target(poses, valid, self.footprint, T_r, camera, *self.lens_size, rays=rays)

    # ------------------------------------------------------------------ training
    def real_losses(self, batch: RealBatch) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
        """J_bimg, J_fcl, J_lbl, J_pose and J_sm on a batch of real sequence samples."""
        cfg = self.loss_cfg
        target, sources, mask = batch["target"], batch["sources"], batch["mask"]
        b, n = target.shape[:2]
        target_in, sources_in = self.color_aug(target, sources)
        features, disps = self.predict_depth(target_in.flatten(0, 1))
        cameras = self.predict_cameras(
            features[-1], b, batch.get("flipped"), intrinsics=batch.get("intrinsics")
        )
        if self.pose_source == "reference":
            T_AB = batch["T_ref"].to(target.dtype)
        else:
            frozen = self.optim_cfg.pose_frozen(self.global_step)  # held after its warm-up
            with torch.set_grad_enabled(torch.is_grad_enabled() and not frozen):
                T_AB = self.predict_poses(target_in, sources_in, batch["source_offsets"], cameras)
        losses: dict[str, torch.Tensor] = {}
        j_bimg = j_lbl = j_fcl = j_sm = target.new_zeros(())
        extras: dict[str, Any] = {"cameras": cameras, "disp": disps[0]}
        # Rays depend on the camera only: one evaluation per lens serves every scale.
        rays_valid = [cameras[a].rays(*self.lens_size) for a in range(n)]
        rays, in_view = [r for r, _ in rays_valid], [v & mask[:, a] for a, (_, v) in enumerate(rays_valid)]
        use_fcl = cfg.fcl and "footprint_poses" in batch
        if use_fcl:  # D_bar: pixel positions through the current camera, values Z
            r_fcl = rays if cfg.fcl_camera_grad else [r.detach() for r in rays]
            poses, valid = batch["footprint_poses"], batch["footprint_valid"]
            foot = [self.footprint_depth(poses, valid, a, cameras[a], r_fcl[a]) for a in range(n)]
            extras["footprint"] = [m for _, m in foot]
        n_scales = len(cfg.scales)
        w = dict(automask=cfg.image and cfg.automask, ssim_weight=cfg.ssim_weight, l1_weight=cfg.l1_weight)
        identity = identity_entries(target, sources, **w)  # auto-masking: the same at every scale
        for scale in cfg.scales:
            coarse = cfg.image_scales == "pyramid" and scale > 0  # J_bimg at the scale's own size
            if not coarse or cfg.lbl or use_fcl:  # the depth at the lens size, where a term reads it
                depth = self.depth_at_input_size(disps[scale]).view(b, n, 1, *self.lens_size)
                z = [self.z_depth(depth[:, a], rays[a]) for a in range(n)]
                points = [rays[a] * z[a] for a in range(n)]  # f_backproj, eq. (bproj)
            if cfg.image:
                if coarse:
                    d = disp_to_depth(disps[scale], self.min_depth, self.max_depth)[1]
                    d, rng = d.view(b, n, 1, *d.shape[-2:]), self.depth_output == "range"
                    level = pyramid_level(d, cameras, target, sources, mask, range_output=rng, **w)
                else:
                    level = (points, target, sources, mask, in_view, identity)
                p, tg, src, m, sc, ident = level
                j_scale = checkpointed_image_loss if cfg.checkpoint else image_loss
                bimg = j_scale(p, cameras, T_AB, src, tg, m, sc, identity=ident, **self._image_args())
                for loss_a in bimg.per_lens:
                    j_bimg = j_bimg + loss_a / n_scales
                if scale == 0:
                    extras.setdefault("recon", bimg.recon)
                    extras.setdefault("choice", bimg.choices)
            if cfg.lbl:
                for a in range(n):
                    r_a = rays[a] if cfg.lbl_camera_grad else rays[a].detach()
                    q = points[a] if cfg.lbl_camera_grad else r_a * self.z_depth(depth[:, a], r_a)
                    j_lbl = j_lbl + lower_boundary_loss(q, in_view[a], self.rig.h_cam) / n_scales
            if use_fcl:  # D_bar is Z
                for a, (gt, gt_mask) in enumerate(foot):
                    z_a = z[a] if cfg.fcl_camera_grad else self.z_depth(depth[:, a], rays[a].detach())
                    j_fcl = j_fcl + footprint_consistency_loss(z_a, gt, gt_mask & in_view[a]) / n_scales
            if cfg.smooth:
                disp_s = disps[scale]
                img_s = F.interpolate(target.flatten(0, 1), disp_s.shape[-2:], mode="area")
                mask_s = F.interpolate(mask.flatten(0, 1).float(), disp_s.shape[-2:], mode="area") > 0.999
                j_sm = j_sm + smoothness_loss(disp_s, img_s, mask_s) / (2**scale) / n_scales
        for on, key, value in (
            (cfg.image, "J_bimg", j_bimg),
            (use_fcl, "J_fcl", j_fcl),
            (cfg.lbl, "J_lbl", j_lbl),
            (cfg.smooth, "J_sm", j_sm),
        ):
            if on:
                losses[key] = value
        if cfg.pose and "T_ref" in batch and self.pose_source == "net":
            losses["J_pose"] = pose_loss(T_AB.flatten(0, 1), batch["T_ref"].flatten(0, 1))
        extras["T_AB"] = T_AB
        return losses, extras

    def sim_losses(self, batch: SimBatch) -> dict[str, torch.Tensor]:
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
        image, gt, mask = batch["image"], batch[key], batch["mask"] & (batch[key] > 0)  # type: ignore[literal-required]
        b, n = image.shape[:2]
        (image_in,) = self.color_aug(image)
        _, disps = self.predict_depth(image_in.flatten(0, 1))
        total = image.new_zeros(())
        limits = {"min_depth": self.min_depth, "max_depth": self.max_depth}
        for scale in cfg.scales:
            depth = self.depth_at_input_size(disps[scale]).view(b, n, 1, *self.lens_size)
            for a in range(n):
                loss = alhashim_depth_loss(depth[:, a], gt[:, a], mask[:, a], **limits, **cfg.depth_weights())
                total = total + loss / len(cfg.scales)
        return {"J_depth": total}

    def objective(self, losses: dict[str, torch.Tensor]) -> torch.Tensor:
        """J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm."""
        weights = self.loss_cfg.term_weights()
        if not losses:
            raise ValueError("loss: every term is switched off (or no batch feeds the active terms)")
        return sum(weights[k] * v for k, v in losses.items())

    def training_step(self, batch: TrainBatch, batch_idx: int) -> dict[str, Any]:
        """``{"loss": J, "extras": ...}``: what the step saw (cameras, disparity, reconstructions, blend
        choices, footprint) for callbacks such as the dashboard panels."""
        # The step's random draws (colour augmentation, tie-breaking noise) come from generators seeded
        # by (seed, rank, step, batch): a run resumed from a checkpoint draws what the uninterrupted
        # run drew, whatever consumed the global RNG in between (docs/checkpoints.md).
        seed = int(os.environ.get("PL_GLOBAL_SEED", 0))
        with seeded_rng(self.device, seed, self.global_rank, self.global_step, batch_idx):
            return self._training_step(batch)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        checkpoint["depth360_skipped_samples"] = self._skipped

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        self._skipped = int(checkpoint.get("depth360_skipped_samples", 0))

    def _training_step(self, batch: TrainBatch) -> dict[str, Any]:
        validate_batch(batch)
        cfg = self.loss_cfg
        losses: dict[str, torch.Tensor] = {}
        extras: dict[str, Any] = {}
        warmup = self.global_step < self.optim_cfg.pose_warmup_steps  # f_pose alone on J_pose first
        if "real" in batch and warmup:
            losses.update(self.pose_warmup_losses(batch["real"]))
        elif "real" in batch and (cfg.image or cfg.fcl or cfg.lbl or cfg.pose or cfg.smooth):
            losses, extras = self.real_losses(batch["real"])
        if "sim" in batch and cfg.depth and not warmup:
            losses.update(self.sim_losses(batch["sim"]))
        total = self.objective(losses)
        bs = next(iter(batch.values()))["mask"].shape[0]
        self.log_dict({f"train/{k}": v.detach() for k, v in losses.items()}, batch_size=bs)
        self.log("train/J", total.detach(), prog_bar=True, batch_size=bs)
        skipped = sum(int(part.get("skipped", torch.zeros(1)).sum()) for part in batch.values())
        if skipped:
            self._skipped += skipped
            self.log("data/skipped_samples", float(self._skipped), batch_size=bs)
        return {"loss": total, "extras": extras}

    # ------------------------------------------------------------------ evaluation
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
        if self.camera.uses_features and self.camera_cfg.flip_average_at_eval:
            features_flip = self.depth_encoder(torch.flip(flat, dims=[-1]))[-1]
        cameras = self.predict_cameras(features[-1], b, None, features_flip, intrinsics)
        # |ray| with Z = 1 is range / Z (1 / cos of the ray angle)
        per_z = torch.stack(
            [torch.linalg.vector_norm(c.rays(*self.lens_size)[0], dim=1, keepdim=True) for c in cameras], 1
        )
        if self.depth_output == "range":
            return depth, depth / per_z, per_z, cameras
        return depth * per_z, depth, per_z, cameras

    # ------------------------------------------------------------------ optimisation
    def configure_optimizers(self):
        return self.optim_cfg.make_optimizer(self.parameters(), self.camera.parameters())

    def on_before_optimizer_step(self, optimizer) -> None:
        self.optim_cfg.set_rates(optimizer, self.global_step)  # a function of the step (decay_steps)
        if self.optim_cfg.camera_held(self.global_step):  # no gradient, not a zero one (OptimConfig)
            for p in self.camera.parameters():
                p.grad = None

    def on_train_end(self) -> None:
        if self._skipped:
            print(f"[depth360] skipped {self._skipped} bad samples during training (on_error=skip)")
