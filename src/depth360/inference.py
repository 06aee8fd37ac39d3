"""Shared pieces of the evaluation, prediction and export tools.

* :func:`load_model` - a :class:`Depth360Module` from a Lightning checkpoint, with optional overrides of
  its evaluation settings (``evaluation``, ``camera``: the module's config dataclasses check the keys);
* :func:`checkpoint_run_config` - the training run's composed config (for its dataset, e.g. the mask);
* :func:`spherical_to_lenses` - an image file's array -> the network's ``(L, 3, h, w)`` lens stack;
* :class:`Depth360Deploy` - the deployment wrapper: spherical image ``(B, 3, h, L w)`` -> depth, the
  camera parameters and the back-projected points, exactly :meth:`Depth360Module.predict_eval`'s values.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import nn

from depth360 import CONF_DIR
from depth360.cameras import AxisymmetricCamera, CameraModel, ParametricCamera, PinholeCamera
from depth360.data.io import IMAGE_SUFFIXES, VIDEO_SUFFIXES, DataError
from depth360.data.transforms import lens_stack, resize_image, split_lenses, to_chw
from depth360.module import Depth360Module
from depth360.nets import disp_to_depth

log = logging.getLogger(__name__)


# ---------------------------------------------------------------------------------------- checkpoints
def checkpoint_path(ckpt: Any, arg: str = "ckpt") -> Path:
    """The checkpoint file named by argument ``arg``; a clear error when it is unset or missing."""
    if ckpt is None or str(ckpt) in ("", "???"):
        raise ValueError(
            f"{arg}: expected the path of a Depth360 checkpoint (.ckpt), e.g. {arg}=/path/last.ckpt"
        )
    path = Path(str(ckpt)).expanduser()
    if path.is_dir():
        raise FileNotFoundError(f"{arg}: {path} is a folder; expected a checkpoint file (.ckpt)")
    if not path.is_file():
        raise FileNotFoundError(f"{arg}: no such checkpoint file: {path}")
    return path


def read_checkpoint(path: Path, arg: str = "ckpt") -> dict:
    """The checkpoint dictionary (memory-mapped: the weights are not read here)."""
    try:
        data = torch.load(path, map_location="cpu", mmap=True, weights_only=False)
    except Exception as exc:  # unpickling errors come in many types
        raise ValueError(f"{arg}: {path} is not a readable PyTorch checkpoint ({exc})") from exc
    if not isinstance(data, Mapping) or "state_dict" not in data:
        raise ValueError(f"{arg}: {path} is not a Lightning checkpoint (no state_dict)")
    hp = data.get("hyper_parameters")
    if not isinstance(hp, Mapping) or "lens_size" not in hp:
        raise ValueError(f"{arg}: {path} is not a Depth360Module checkpoint (no Depth360 hyper-parameters)")
    return dict(data)


def _plain(value: Any) -> Any:
    if isinstance(value, DictConfig | ListConfig):
        return OmegaConf.to_container(value, resolve=True)
    return value


def load_model(
    ckpt: Any,
    *,
    evaluation: Mapping | None = None,
    camera: Mapping | None = None,
    map_location: str | torch.device = "cpu",
    arg: str = "ckpt",
) -> Depth360Module:
    """The trained module of a checkpoint, in eval mode.

    Args:
        ckpt: checkpoint path (Lightning's ModelCheckpoint files).
        evaluation: overrides of the module's ``evaluation`` settings (:class:`EvalConfig` keys:
            ``min_depth``, ``max_depth``, ``median_scaling``, ``camera_error_size``, ``z_max_angle_deg``,
            ``reference_rows``).
        camera: overrides of its ``camera`` settings that do not change the weights, e.g.
            ``flip_average_at_eval`` or ``lookup``. ``None`` values keep the checkpoint's.
    """
    path = checkpoint_path(ckpt, arg)
    hp = read_checkpoint(path, arg)["hyper_parameters"]
    overrides: dict[str, Any] = {}
    for key, extra in (("evaluation", evaluation), ("camera", camera)):
        extra = {k: v for k, v in dict(_plain(extra) or {}).items() if v is not None}
        if extra:
            overrides[key] = {**dict(hp.get(key) or {}), **dict(extra)}
    model = Depth360Module.load_from_checkpoint(path, map_location=map_location, **overrides)
    return model.eval()


def checkpoint_run_config(ckpt: Any, checkpoint: Mapping | None = None) -> DictConfig | None:
    """The composed config of the run that wrote ``ckpt``, or None when it cannot be found.

    Looked for, in order: a ``depth360_config`` entry of the checkpoint, the run folder's
    ``.hydra/config.yaml`` (``python train.py``) and the CSV logger's ``hparams.yaml`` (which holds the
    whole resolved config). The run folder is the checkpoint folder's parent
    (``${paths.output_dir}/checkpoints/<file>.ckpt``).
    """
    path = Path(str(ckpt)).expanduser()
    if checkpoint is None and path.is_file():
        try:
            checkpoint = read_checkpoint(path)
        except ValueError:
            checkpoint = None
    stored = (checkpoint or {}).get("depth360_config")
    if isinstance(stored, Mapping) and "data" in stored:
        return OmegaConf.create(dict(stored))
    run = path.parent.parent
    candidates = [run / ".hydra" / "config.yaml"]
    candidates += sorted((run / "csv").glob("version_*/hparams.yaml"), key=lambda p: p.stat().st_mtime)[::-1]
    for cand in candidates:
        if not cand.is_file():
            continue
        try:
            cfg = OmegaConf.load(cand)
        except Exception:  # a malformed file is no config
            continue
        if isinstance(cfg, DictConfig) and "data" in cfg:
            return cfg
    return None


# ---------------------------------------------------------------------------------------- images
def expected_aspect(model: Depth360Module) -> float:
    """Width / height of the images the model takes (2 for square lenses side by side)."""
    h, w = model.lens_size
    return model.n_lenses * w / h


def check_aspect(shape: tuple[int, ...], model: Depth360Module, name: str, tolerance: float = 0.02) -> None:
    """An image of another aspect ratio than the model's input is an error naming the file."""
    height, width = shape[:2]
    want = expected_aspect(model)
    got = width / height
    if abs(got / want - 1.0) > tolerance:
        lh, lw = model.lens_size
        layout = f"{model.n_lenses} lenses of {lw}x{lh} side by side" if model.n_lenses > 1 else f"{lw}x{lh}"
        raise DataError(
            f"{name}: wrong aspect ratio {width}x{height} ({got:.3f}:1); the model takes "
            f"{want:g}:1 images ({layout}; e.g. {model.n_lenses * 128 * lw // lh}x128)"
        )


def spherical_to_lenses(image: np.ndarray, model: Depth360Module) -> torch.Tensor:
    """``(H, W, 3)`` float RGB in [0, 1] (front | back for two lenses) -> ``(L, 3, h, w)`` at the lens size.

    Resampled as the data loaders do (:func:`depth360.data.transforms.lens_stack`: split, then area
    resampling per lens); widths not divisible by the number of lenses are resized whole first.
    """
    n, (h, w) = model.n_lenses, model.lens_size
    if image.shape[1] % n:
        image = resize_image(image, (image.shape[0], n * w))
    return lens_stack(image, n, (h, w), "image")


def mask_to_lenses(mask: np.ndarray, n_lenses: int, size: tuple[int, int]) -> torch.Tensor:
    """``(H, W)`` bool mask of the spherical image -> ``(L, 1, h, w)`` bool at lens size ``size``
    (conservative resampling)."""
    h, w = size
    if mask.shape[1] % n_lenses:
        mask = resize_image(mask.astype(np.float32), (mask.shape[0], n_lenses * w)) >= 0.999
    return lens_stack(mask, n_lenses, (h, w), "mask")


def spherical_to_lens_images(image: np.ndarray, n_lenses: int) -> torch.Tensor:
    """``(H, W, C)`` side-by-side array -> ``(L, C, H, W / L)`` at the input's own size (a width that
    does not divide is area-resampled to the nearest one that does)."""
    if image.shape[1] % n_lenses:
        width = max(n_lenses, round(image.shape[1] / n_lenses) * n_lenses)
        image = resize_image(image, (image.shape[0], width))
    return torch.stack([to_chw(x) for x in split_lenses(image, n_lenses)])


def depth_at_size(
    depth: torch.Tensor, valid: torch.Tensor, cameras: list[CameraModel], size: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Z-depth predicted at the network's lens size, resampled to another lens size.

    Z is not a quantity to interpolate near a fisheye's rim (it falls to 0 at 90 degrees from the axis),
    so the range (distance along each pixel's ray) is resampled, weighted by the valid pixels so that no
    invalid value bleeds in, and turned back into Z along the rays of the output pixels: the camera
    models work in normalised image units, so each lens's rays are exact at any size.

    Args:
        depth: ``(B, L, 1, h, w)`` Z-depth.
        valid: ``(B, L, 1, h, w)`` bool: pixels with a prediction (in the lens's view, in the mask).
        cameras: per lens, its batch of ``B`` cameras.
        size: ``(H, W)`` of one output lens image.

    Returns:
        depth ``(B, L, 1, H, W)`` (0 where invalid) and valid ``(B, L, 1, H, W)`` bool: in the camera's
        view at the output pixel and covered by valid input pixels for at least half its weight.
    """
    b, n, _, h, w = depth.shape
    if valid.shape != depth.shape:
        raise ValueError(f"valid: expected the shape of depth {tuple(depth.shape)}, got {tuple(valid.shape)}")
    if len(cameras) != n:
        raise ValueError(f"cameras: expected one per lens ({n}), got {len(cameras)}")
    size = (int(size[0]), int(size[1]))
    if size == (h, w):
        return torch.where(valid, depth, torch.zeros_like(depth)), valid
    out_depth, out_valid = [], []
    for lens in range(n):
        rays, _ = cameras[lens].rays(h, w)
        weight = valid[:, lens].to(depth.dtype)
        rng = torch.where(valid[:, lens], depth[:, lens] * rays.norm(dim=1, keepdim=True), 0.0)
        num = F.interpolate(rng * weight, size=size, mode="bilinear", align_corners=False, antialias=True)
        den = F.interpolate(weight, size=size, mode="bilinear", align_corners=False, antialias=True)
        rays_out, in_view = cameras[lens].rays(*size)
        ok = in_view & (den >= 0.5)
        z = num / den.clamp_min(1e-6) / rays_out.norm(dim=1, keepdim=True)
        out_depth.append(torch.where(ok, z, torch.zeros_like(z)))
        out_valid.append(ok)
    return torch.stack(out_depth, 1), torch.stack(out_valid, 1)


def lenses_to_spherical(x: torch.Tensor) -> torch.Tensor:
    """``(..., L, C, h, w)`` -> ``(..., C, h, L w)`` (lenses side by side)."""
    return torch.cat(list(x.unbind(-4)), dim=-1)


def rgb_stack_to_uint8(stack: torch.Tensor) -> np.ndarray:
    """``(L, 3, h, w)`` float in [0, 1] -> ``(L, h, w, 3)`` uint8."""
    return (stack.clamp(0, 1) * 255.0 + 0.5).to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


# ---------------------------------------------------------------------------------------- deployment
class Depth360Deploy(nn.Module):
    """Depth and camera of a trained module for deployment (TorchScript / ONNX export).

    ``forward(image (B, 3, h, L w))`` in [0, 1], lenses side by side (front | back) at the model's lens
    size, returns a tuple in the order of :attr:`output_names`:

    * ``depth (B, L, h, w)``: Z-depth in metres of each lens (the module's ``predict_eval``);
    * ``points (B, L, 3, h, w)``: each pixel back-projected with its lens's predicted camera, in that
      lens's frame (x right, y down, z forward); ``valid (B, L, h, w)`` bool: the pixel's ray is in
      the camera model's view (combine with the dataset's mask M);
    * for axisymmetric cameras (learned, learned_global, known): ``b, h (B, L, N_b + 1)``, ``r, o (B, L,
      2)``, the surface breakpoints and Part I of the model; for pinhole cameras ``K (B, L, 3, 3)``;
      for parametric ones (learned_ucm / _eucm / _ds) ``intrinsics (B, L, P)``.

    Args:
        module: the trained :class:`Depth360Module`.
        lookup: the axisymmetric surface lookup in the exported graph (``active``: searchsorted, the
            module's default; ``min``: the paper's min over all lines, the same values); None keeps
            the module's.
        flip_average: average the camera of an image and of its mirror image (the module's
            ``flip_average_at_eval``; None keeps the module's setting).
    """

    def __init__(
        self, module: Depth360Module, *, lookup: str | None = None, flip_average: bool | None = None
    ) -> None:
        super().__init__()
        # The networks and the camera provider as submodules (their weights and buffers are the
        # graph's); the LightningModule itself is held outside the module tree (tracing probes every
        # attribute of submodules, and a LightningModule's ``trainer`` raises when detached).
        self.depth_encoder = module.depth_encoder
        self.depth_decoder = module.depth_decoder
        self.camera = module.camera
        object.__setattr__(self, "_module", module)
        self.n_lenses = module.n_lenses
        self.lens_size = module.lens_size
        cfg = module.camera_cfg
        self.camera_model = cfg.model
        self.lookup = lookup or cfg.lookup
        if self.lookup not in ("active", "min"):
            raise ValueError(f"lookup: expected 'active' or 'min', got {self.lookup!r}")
        self.flip_average = bool(cfg.flip_average_at_eval if flip_average is None else flip_average)
        names = ["depth", "points", "valid"]
        if cfg.model in ("learned", "learned_global", "known"):
            names += ["b", "h", "r", "o"]
        elif cfg.model == "pinhole":
            names += ["K"]
        elif cfg.model.startswith("learned_"):
            names += ["intrinsics"]
        self.output_names: list[str] = names

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, ...]:
        m = self._module
        n, (h, w) = self.n_lenses, self.lens_size
        b = image.shape[0]
        lenses = image.unflatten(-1, (n, w)).permute(0, 3, 1, 2, 4)  # (B, L, 3, h, w)
        flat = lenses.flatten(0, 1)
        features_flip = None
        if self.camera.uses_features and self.flip_average:
            # One encoder call over the images and their mirror images (batch-norm is in eval mode, so
            # each image's features are its own): better use of the cores than two calls.
            both = self.depth_encoder(torch.cat([flat, torch.flip(flat, dims=[-1])]))
            features = [f[: b * n] for f in both]
            features_flip = both[-1][b * n :]
        else:
            features = self.depth_encoder(flat)
        disp = self.depth_decoder(features)[0]
        depth = disp_to_depth(disp, m.min_depth, m.max_depth)[1].view(b, n, h, w)
        cameras = self.camera(features[-1], b, None, features_flip)
        if isinstance(cameras[0], AxisymmetricCamera):
            cameras = [c.with_lookup(self.lookup) for c in cameras]  # type: ignore[union-attr]
        rays, valid = [], []
        for cam in cameras:
            r, v = cam.rays(h, w)
            rays.append(r)
            valid.append(v[:, 0])
        ray_stack = torch.stack(rays, 1)  # (B, L, 3, h, w), Z = 1
        depth = m.z_depth(depth.flatten(0, 1).unsqueeze(1), ray_stack.flatten(0, 1)).view(b, n, h, w)
        points = ray_stack * depth.unsqueeze(2)
        out: list[torch.Tensor] = [depth, points, torch.stack(valid, 1)]
        return tuple(out + list(camera_outputs(cameras).values()))


def camera_outputs(cameras: list) -> dict[str, torch.Tensor]:
    """The camera outputs of :class:`Depth360Deploy` of one camera batch per lens: ``b, h, r, o (B, L, .)``
    of axisymmetric cameras, ``K (B, L, 3, 3)`` of pinhole ones, ``intrinsics (B, L, P)`` of parametric
    ones (UCM / EUCM / double sphere, :data:`depth360.cameras.parametric.PARAM_NAMES`)."""
    if isinstance(cameras[0], AxisymmetricCamera):
        return {k: torch.stack([getattr(c, k) for c in cameras], 1) for k in "bhro"}
    if isinstance(cameras[0], PinholeCamera):
        return {"K": torch.stack([c.K for c in cameras], 1)}
    if isinstance(cameras[0], ParametricCamera):
        return {"intrinsics": torch.stack([c.params for c in cameras], 1)}
    return {}


def reference_outputs(module: Depth360Module, image: torch.Tensor) -> dict[str, torch.Tensor]:
    """The eager module's values of :class:`Depth360Deploy`'s outputs for ``image (B, 3, h, L w)``.

    Computed through :meth:`Depth360Module.predict_eval` (the evaluation path), not the wrapper, so an
    export checked against it is checked against the model.
    """
    n, (h, w) = module.n_lenses, module.lens_size
    lenses = image.unflatten(-1, (n, w)).permute(0, 3, 1, 2, 4)
    with torch.inference_mode():
        depth, cameras = module.predict_eval(lenses)
        out = {"depth": depth[:, :, 0]}
        rays = [cam.rays(h, w) for cam in cameras]
        out["points"] = torch.stack([r for r, _ in rays], 1) * depth
        out["valid"] = torch.stack([v[:, 0] for _, v in rays], 1)
        out.update(camera_outputs(cameras))
    return out


def output_differences(reference: Mapping[str, torch.Tensor], outputs: Mapping[str, Any]) -> dict[str, float]:
    """Max abs difference of each output against the reference.

    ``points`` are compared as unit directions on the pixels both call valid: their Z is the depth
    (rays have Z = 1), compared as ``depth``, and their length grows without bound towards the
    90-degree rim, where ``|p| = Z / cos(theta)`` turns a 1e-7 change of the camera into a 1e-4
    relative change of the point (``points_rel`` reports that, relative to ``max(1, |p|)``).
    ``valid`` is the fraction of pixels whose flag differs.
    """
    diffs: dict[str, float] = {}
    got_all = {k: torch.as_tensor(np.asarray(v)) for k, v in outputs.items()}
    for name, ref in reference.items():
        got = got_all[name].to(ref.device)
        if got.shape != ref.shape:
            raise ValueError(
                f"{name}: exported output has shape {tuple(got.shape)}, expected {tuple(ref.shape)}"
            )
        if name == "valid":
            diffs[name] = float((got.bool() != ref.bool()).float().mean())
        elif name == "points":
            both = (reference["valid"] & got_all["valid"].bool()).unsqueeze(2).expand_as(ref)
            g, r = got.double(), ref.double()
            unit = (g / g.norm(dim=2, keepdim=True) - r / r.norm(dim=2, keepdim=True)).abs()
            rel = (g - r).abs() / r.abs().clamp_min(1.0)
            zero = torch.zeros_like(rel)
            diffs[name] = float(torch.where(both, unit, zero).max())
            diffs["points_rel"] = float(torch.where(both, rel, zero).max())
        else:
            diffs[name] = float((got.double() - ref.double()).abs().max())
    return diffs


__all__ = [
    "CONF_DIR",
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "Depth360Deploy",
    "output_differences",
    "reference_outputs",
    "check_aspect",
    "checkpoint_path",
    "checkpoint_run_config",
    "expected_aspect",
    "lenses_to_spherical",
    "load_model",
    "mask_to_lenses",
    "read_checkpoint",
    "rgb_stack_to_uint8",
    "spherical_to_lenses",
    "split_lenses",
    "to_chw",
]
