"""Parametric fisheye cameras with learnable intrinsics: unified (UCM), extended unified (EUCM) and
double sphere (DS), the models of Usenko et al. (3DV 2018) that TRI's vidar learns per dataset.

Each is a batch of cameras with intrinsics in Depth360's normalised image units (design notes §2:
``u, v`` in [-1, 1], ``fx = 2 fx_px / W``; the principal point ``(cx, cy)`` is measured from the
image centre). With ``x = (X, Y, Z)`` and ``d = |x|``:

=====  ==========================================================  ===================
model  projection ``u = fx X / den + cx``, ``v = fy Y / den + cy``  parameters
=====  ==========================================================  ===================
UCM    ``den = alpha d + (1 - alpha) Z``                           fx fy cx cy alpha
EUCM   ``den = alpha sqrt(beta (X^2 + Y^2) + Z^2) + (1 - alpha) Z``   fx fy cx cy alpha beta
DS     ``den = alpha d2 + (1 - alpha) (xi d + Z)``,                  fx fy cx cy xi alpha
       ``d2 = sqrt(X^2 + Y^2 + (xi d + Z)^2)``
=====  ==========================================================  ===================

UCM is EUCM at ``beta = 1``; DS at ``xi = 0`` is EUCM at ``beta = 1``. Unprojection is closed-form for all
three (the paper's equations). As everywhere in Depth360, a camera covers rays in front of the lens
(``Z > 0``, up to 90 degrees from the axis); rays beyond are out of view, as for the axisymmetric model.
"""

from __future__ import annotations

import torch

from depth360.cameras.base import CameraModel, in_image
from depth360.utils.checks import check_shape

#: Number of parameters of each model, in the order of the table above.
PARAM_NAMES = {
    "ucm": ("fx", "fy", "cx", "cy", "alpha"),
    "eucm": ("fx", "fy", "cx", "cy", "alpha", "beta"),
    "ds": ("fx", "fy", "cx", "cy", "xi", "alpha"),
}

#: Smallest Z of a ray that counts as in front of the lens (rays are scaled to Z = 1).
_MIN_RAY_Z = 1e-4


def _split(params: torch.Tensor, model: str) -> dict[str, torch.Tensor]:
    names = PARAM_NAMES[model]
    check_shape("params", params, ("B", len(names)))
    return {n: params[:, i : i + 1] for i, n in enumerate(names)}


def _sqrt(x: torch.Tensor) -> torch.Tensor:
    # Clamped: the invalid region's values are masked, but their gradient must stay finite.
    return torch.sqrt(x.clamp_min(1e-12))


def parametric_project(
    points: torch.Tensor, params: torch.Tensor, model: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project camera-frame points.

    Args:
        points: ``(B, N, 3)``.
        params: ``(B, P)`` intrinsics in the order of :data:`PARAM_NAMES` ``[model]``.
        model: ``ucm``, ``eucm`` or ``ds``.

    Returns:
        ``uv (B, N, 2)`` normalised and ``valid (B, N)``: the point is in the model's projection domain
        (the papers' Omega), in front of the lens and inside the image.
    """
    p = _split(params, model)
    x, y, z = points.unbind(-1)
    alpha = p["alpha"]
    w1 = torch.where(alpha <= 0.5, alpha / (1 - alpha), (1 - alpha) / alpha)
    r2 = x * x + y * y
    if model == "ds":
        xi = p["xi"]
        d1 = _sqrt(r2 + z * z)
        zs = xi * d1 + z
        d2 = _sqrt(r2 + zs * zs)
        den = alpha * d2 + (1 - alpha) * zs
        w2 = (w1 + xi) / _sqrt(2 * w1 * xi + xi * xi + 1)
        domain = z > -w2 * d1
    else:
        beta = p["beta"] if model == "eucm" else torch.ones_like(alpha)
        d = _sqrt(beta * r2 + z * z)
        den = alpha * d + (1 - alpha) * z
        domain = z > -w1 * d
    safe = torch.where(den.abs() > 1e-9, den, torch.ones_like(den))
    uv = torch.stack([p["fx"] * x / safe + p["cx"], p["fy"] * y / safe + p["cy"]], dim=-1)
    valid = domain & (den > 1e-9) & (z > CameraModel.min_depth) & in_image(uv)
    return uv, valid


def parametric_unproject(
    uv: torch.Tensor, params: torch.Tensor, model: str
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rays of normalised image points.

    Args:
        uv: ``(B, N, 2)``.
        params: ``(B, P)`` (see :func:`parametric_project`).

    Returns:
        ``rays (B, N, 3)`` scaled to Z = 1 and ``valid (B, N)``: inside the model's unprojection domain
        and in front of the lens (Z > 0). Invalid rays are finite (masked by callers).
    """
    p = _split(params, model)
    mx = (uv[..., 0] - p["cx"]) / p["fx"]
    my = (uv[..., 1] - p["cy"]) / p["fy"]
    r2 = mx * mx + my * my
    alpha = p["alpha"]
    beta = p["beta"] if model == "eucm" else torch.ones_like(alpha)
    arg = 1 - (2 * alpha - 1) * beta * r2
    domain = arg >= 0
    mz = (1 - beta * alpha * alpha * r2) / (alpha * _sqrt(arg) + 1 - alpha)
    if model == "ds":
        xi = p["xi"]
        k = (mz * xi + _sqrt(mz * mz + (1 - xi * xi) * r2)) / (mz * mz + r2)
        domain = domain & (mz * mz + (1 - xi * xi) * r2 >= 0)
        rx, ry, rz = k * mx, k * my, k * mz - xi
    else:
        rx, ry, rz = mx, my, mz
    front = rz > _MIN_RAY_Z
    # Rays at or beyond 90 degrees are out of view; flooring Z keeps them finite and pointing at the
    # rim in their own azimuth (as the axisymmetric model's rim floor does).
    rz_safe = rz.clamp_min(_MIN_RAY_Z)
    rays = torch.stack([rx / rz_safe, ry / rz_safe, torch.ones_like(rz)], dim=-1)
    return rays, domain & front


class ParametricCamera(CameraModel):
    """A batch of UCM, EUCM or double-sphere cameras.

    Args:
        params: ``(B, P)`` intrinsics (:data:`PARAM_NAMES`).
        model: ``ucm``, ``eucm`` or ``ds``.
    """

    def __init__(self, params: torch.Tensor, model: str) -> None:
        if model not in PARAM_NAMES:
            raise ValueError(f"model: expected one of {sorted(PARAM_NAMES)}, got {model!r}")
        check_shape("params", params, ("B", len(PARAM_NAMES[model])))
        if not params.dtype.is_floating_point:
            raise ValueError(f"params: expected a floating dtype, got {params.dtype}")
        self.params, self.model = params, model

    @property
    def batch_size(self) -> int:
        return int(self.params.shape[0])

    @property
    def dtype(self) -> torch.dtype:
        return self.params.dtype

    @property
    def device(self) -> torch.device:
        return self.params.device

    def unproject_uv(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_uv(uv)
        return parametric_unproject(uv, self.params, self.model)

    def project_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_points(points)
        return parametric_project(points, self.params, self.model)

    def to_vector(self) -> torch.Tensor:
        """``(B, P)``: the parameters (what :class:`~depth360.metrics.MeanCamera` averages)."""
        return self.params

    def from_vector(self, vector: torch.Tensor) -> ParametricCamera:
        """A camera of the same model from ``(B, P)`` parameters."""
        return ParametricCamera(vector, self.model)

    def __getitem__(self, index) -> ParametricCamera:
        p = self.params[index]
        return ParametricCamera(p.unsqueeze(0) if p.dim() == 1 else p, self.model)

    def __repr__(self) -> str:
        return f"ParametricCamera({self.model}, B={self.batch_size})"


def initial_parameters(model: str) -> tuple[float, ...]:
    """The untrained camera: centred, ``alpha = 0.5`` (``beta = 1``, ``xi = 0``: all three are then the
    stereographic model), focal length placing the 90-degree ray on the image circle of radius 1 - the
    same "mid-range" start as the learned axisymmetric camera."""
    # At theta = 90 deg (X = 1, Z = 0): den = alpha sqrt(beta) (UCM / EUCM),
    # alpha sqrt(1 + xi^2) + (1 - alpha) xi (DS); u = fx / den = 1 needs fx = den.
    alpha = 0.5
    f = alpha
    values = {"fx": f, "fy": f, "cx": 0.0, "cy": 0.0, "alpha": alpha, "beta": 1.0, "xi": 0.0}
    return tuple(values[n] for n in PARAM_NAMES[model])


__all__ = [
    "PARAM_NAMES",
    "ParametricCamera",
    "initial_parameters",
    "parametric_project",
    "parametric_unproject",
]
