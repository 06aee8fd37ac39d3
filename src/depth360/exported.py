"""The evaluation's predictions from a deployed file instead of the networks.

``python -m depth360.eval ckpt=<ckpt> exported=<file.onnx | file.pt>`` runs the module's test loop (the
same sets, metrics, reference rows and lens errors) with depth and cameras computed by the exported
graph (:class:`depth360.inference.Depth360Deploy`'s outputs): the numbers of the file a robot runs,
e.g. an int8 ONNX export (``python -m depth360.export format=onnx quantize=int8``) beside its float
model. The checkpoint still supplies the evaluation settings and the camera type.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from depth360.cameras import AxisymmetricCamera, CameraModel, ParametricCamera, PinholeCamera
from depth360.export import load_torchscript, onnx_session, run_onnx, run_torchscript
from depth360.inference import lenses_to_spherical
from depth360.module import Depth360Module

SUFFIXES = (".onnx", ".pt")


class ExportedViews:
    """``(B, L, 3, h, w)`` lens images -> range, Z-depth, ``range / Z`` ``(B, L, 1, h, w)`` and the cameras,
    as :meth:`Depth360Module.predict_eval_views` returns them, from an exported file.

    The export's batch size is fixed: batches are cut to it, the last one padded with repeats of its
    own images (their outputs dropped).

    Args:
        path: an ONNX (``.onnx``, run in onnxruntime) or TorchScript (``.pt``) export of ``module``.
        module: the checkpoint's module (lens size, lenses, camera type).
        threads: intra-op threads of the runtime (None: its default).
    """

    def __init__(self, path: str | Path, module: Depth360Module, threads: int | None = None) -> None:
        self.path = Path(path).expanduser()
        if not self.path.is_file():
            raise FileNotFoundError(f"exported: no such file: {self.path}")
        if self.path.suffix not in SUFFIXES:
            raise ValueError(f"exported: expected a {' or '.join(SUFFIXES)} export, got {self.path.name}")
        self.n_lenses, self.lens_size = module.n_lenses, tuple(module.lens_size)
        self.camera_model = module.camera_cfg.model
        h, w = self.lens_size
        if self.path.suffix == ".onnx":
            self._session = onnx_session(self.path, threads)
            inp = self._session.get_inputs()[0]
            self.names = [o.name for o in self._session.get_outputs()]
            shape = list(inp.shape)
        else:
            extra = {"depth360.json": ""}
            self._module = load_torchscript(self.path, extra_files=extra)
            meta = json.loads(extra["depth360.json"] or "{}")
            if "input" not in meta:
                raise ValueError(
                    f"exported: {self.path} has no depth360.json metadata (not a depth360 export)"
                )
            self.names, shape = list(meta["outputs"]), list(meta["input"]["shape"])
        if shape[1:] != [3, h, self.n_lenses * w]:
            raise ValueError(
                f"exported: {self.path} takes images of shape {shape}, the checkpoint's model "
                f"(B, 3, {h}, {self.n_lenses * w}): export the same checkpoint"
            )
        self.batch_size = int(shape[0])

    def _run(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.path.suffix == ".onnx":
            out = run_onnx(self._session, x)
            return {k: torch.from_numpy(np.asarray(v)) for k, v in zip(self.names, out)}
        return dict(zip(self.names, run_torchscript(self._module, x)))

    def cameras(self, out: dict[str, torch.Tensor]) -> list[CameraModel]:
        """One camera batch per lens from the export's camera outputs."""
        lenses = range(self.n_lenses)
        if "b" in out:
            return [
                AxisymmetricCamera(*(out[k][:, i].float() for k in "bhro"), validate=False) for i in lenses
            ]
        if "K" in out:
            return [PinholeCamera(out["K"][:, i].float()) for i in lenses]
        if "intrinsics" in out:
            model = self.camera_model.removeprefix("learned_")
            return [ParametricCamera(out["intrinsics"][:, i].float(), model) for i in lenses]
        raise ValueError(f"exported: {self.path} has no camera outputs (got {self.names})")

    def __call__(
        self, images: torch.Tensor, intrinsics: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, list[CameraModel]]:
        b, h, w = images.shape[0], *images.shape[-2:]
        x = lenses_to_spherical(images.detach().float().cpu())
        parts: list[dict[str, torch.Tensor]] = []
        for start in range(0, b, self.batch_size):
            chunk = x[start : start + self.batch_size]
            k = chunk.shape[0]
            if k < self.batch_size:
                chunk = torch.cat([chunk, chunk[torch.arange(self.batch_size - k) % k]])
            parts.append({name: v[:k] for name, v in self._run(chunk.contiguous()).items()})
        out = {name: torch.cat([p[name] for p in parts]).to(images.device) for name in parts[0]}
        cameras = self.cameras(out)
        z = out["depth"].float().unsqueeze(2)  # (B, L, 1, h, w)
        per_z = torch.stack(
            [torch.linalg.vector_norm(cam.rays(h, w)[0], dim=1, keepdim=True) for cam in cameras], 1
        )
        return z * per_z, z, per_z, cameras
