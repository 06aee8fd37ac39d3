"""The learnable axisymmetric camera model of Depth360 (paper §III-B).

Part I maps normalised pixels to the XY plane of the camera frame::

    [x, y] = diag(1 / r_x, 1 / r_y) [u, v] + [o_x, o_y]            (eq. camera_1)

Part II is a projection surface on the WZ plane (W = radial distance in XY), axisymmetric about Z:
a concave chain of ``N_b`` line segments through breakpoints ``(b_j, h_j)``, ``j = 0..N_b``, with
``b_0 = 0 < b_1 < ... < b_N = 1`` and ``h_N = 0`` (the unit circle is the 90-degree rim). Segment
``j`` lies on ``Z = alpha_j W + beta_j`` (eq. line_pc). Because the surface is concave (a dome),

* back-projection:  ``z = min_j(alpha_j w + beta_j)`` at ``w = |(x, y)|``         (eq. min_back)
  and ``X = Z x / z, Y = Z y / z``;
* projection:       ``z = min_j(gamma beta_j / (gamma - alpha_j))``, ``gamma = Z / W``  (eq. min_proj)
  and ``[x, y] = (w / W) [X, Y]`` with ``w = z / gamma``.

``z`` is clamped to ``[h_N, h_0]``; points with ``w > 1`` or behind the lens are out of view.

Two lookups evaluate the surface. ``"min"`` is the paper's formula (every point against every
line: a ``(P, N_b)`` intermediate). ``"active"`` (default) finds each point's segment with
``searchsorted`` and gathers that one line: the same values, and the same gradients (the min's
gradient also reaches only the active line), in O(P) memory.

Projection is evaluated in the equivalent form ``z_j = Z beta_j / (Z - alpha_j W)``, which avoids
``gamma = Z / W`` blowing up on the optical axis; ``w / W = z / Z``.
"""

from __future__ import annotations

import math
from typing import Literal

import torch

from depth360.cameras.base import CameraModel, in_image
from depth360.utils.checks import (
    check_finite,
    check_range,
    check_same_batch,
    check_shape,
    value_checks_enabled,
)

Lookup = Literal["active", "min"]

#: Tolerance of the structural checks on explicit breakpoints (endpoints, concavity).
_TOL = 1e-4
#: Smallest surface height used as a divisor, relative to h_0.
_RIM_FLOOR = 1e-4


def _radius(xy: torch.Tensor) -> torch.Tensor:
    """``|(x, y)|`` of ``(..., 2)``; written out because linalg.vector_norm over a size-2 last
    dimension is several times slower on the CPU (and its gradient is NaN at 0, which this one
    also has - callers keep points off the origin)."""
    return torch.sqrt(xy[..., 0] * xy[..., 0] + xy[..., 1] * xy[..., 1])


def surface_lines(b: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Lines through consecutive breakpoints.

    Args:
        b, h: ``(B, N+1)`` breakpoints.

    Returns:
        alpha, beta ``(B, N)``: segment ``j`` (1-based in the paper) lies on ``Z = alpha W + beta``.
    """
    db = b[:, 1:] - b[:, :-1]
    alpha = (h[:, 1:] - h[:, :-1]) / db
    beta = h[:, :-1] - alpha * b[:, :-1]
    return alpha, beta


def surface_height(
    w: torch.Tensor, b: torch.Tensor, h: torch.Tensor, lookup: Lookup = "active"
) -> torch.Tensor:
    """Surface height ``z(w)`` (unclamped; the last line extends beyond ``w = 1``).

    Args:
        w: ``(B, P)`` radial distances >= 0.
        b, h: ``(B, N+1)`` breakpoints of a concave surface.
        lookup: ``"active"`` (searchsorted) or ``"min"`` (paper's min over all lines).

    Returns:
        ``(B, P)`` heights.
    """
    alpha, beta = surface_lines(b, h)
    if lookup == "min":
        return (alpha.unsqueeze(1) * w.unsqueeze(-1) + beta.unsqueeze(1)).amin(dim=-1)
    if lookup != "active":
        raise ValueError(f"lookup: expected 'active' or 'min', got {lookup!r}")
    idx = torch.searchsorted(b[:, 1:-1].contiguous(), w.detach().contiguous())
    # The same line written through its outer breakpoint, h_j + alpha_j (w - b_j): near the rim
    # (h_N = 0) this avoids the cancellation of alpha w + beta in float32.
    return torch.gather(h[:, 1:], 1, idx) + torch.gather(alpha, 1, idx) * (w - torch.gather(b[:, 1:], 1, idx))


def ray_height(
    big_w: torch.Tensor, big_z: torch.Tensor, b: torch.Tensor, h: torch.Tensor, lookup: Lookup = "active"
) -> torch.Tensor:
    """Height ``z`` where the ray from the origin through ``(W, Z)`` meets the surface.

    Args:
        big_w, big_z: ``(B, P)`` radial distance and depth of 3D points, ``Z > 0``.
        b, h: ``(B, N+1)`` breakpoints of a concave, non-increasing surface.

    Returns:
        ``(B, P)`` intersection heights (unclamped).
    """
    alpha, beta = surface_lines(b, h)
    if lookup == "min":
        num = big_z.unsqueeze(-1) * beta.unsqueeze(1)
        den = big_z.unsqueeze(-1) - alpha.unsqueeze(1) * big_w.unsqueeze(-1)
        return (num / den).amin(dim=-1)
    if lookup != "active":
        raise ValueError(f"lookup: expected 'active' or 'min', got {lookup!r}")
    # The breakpoints' ray parameter s = b / (b + h) grows monotonically from 0 (axis) to 1 (rim).
    s_breaks = b[:, 1:-1] / (b[:, 1:-1] + h[:, 1:-1])
    s = big_w / (big_w + big_z)
    idx = torch.searchsorted(s_breaks.detach().contiguous(), s.detach().contiguous())
    a_j, b_j = torch.gather(alpha, 1, idx), torch.gather(beta, 1, idx)
    return big_z * b_j / (big_z - a_j * big_w)


class AxisymmetricCamera(CameraModel):
    """A batch of learnable axisymmetric cameras.

    Args:
        b: ``(B, N+1)`` radial breakpoints, strictly increasing from 0 to 1.
        h: ``(B, N+1)`` heights, non-increasing to ``h_N = 0``, concave (slopes non-increasing).
        r: ``(B, 2)`` ``(r_x, r_y) > 0`` (field of view, eq. camera_1).
        o: ``(B, 2)`` ``(o_x, o_y)`` offset of the optical axis in the XY plane.
        lookup: ``"active"`` (default) or ``"min"`` (the paper's formula, for reference).
        validate: check the structural constraints (value checks; off for network outputs,
            which satisfy them by construction).
    """

    def __init__(
        self,
        b: torch.Tensor,
        h: torch.Tensor,
        r: torch.Tensor,
        o: torch.Tensor,
        *,
        lookup: Lookup = "active",
        validate: bool = True,
    ) -> None:
        n1 = check_shape("b", b, ("B", "N1"))["N1"]
        check_shape("h", h, (b.shape[0], n1))
        check_shape("r", r, (b.shape[0], 2))
        check_shape("o", o, (b.shape[0], 2))
        if n1 < 2:
            raise ValueError(f"b: expected at least 2 breakpoints (N_b >= 1), got {n1}")
        if lookup not in ("active", "min"):
            raise ValueError(f"lookup: expected 'active' or 'min', got {lookup!r}")
        check_same_batch(b=b, h=h, r=r, o=o)
        dtypes = {t.dtype for t in (b, h, r, o)}
        if len(dtypes) != 1 or not next(iter(dtypes)).is_floating_point:
            raise ValueError(f"b, h, r, o: expected one floating dtype, got {sorted(map(str, dtypes))}")
        if validate and value_checks_enabled():
            self._validate(b, h, r, o)
        self.b, self.h, self.r, self.o = b, h, r, o
        self.lookup: Lookup = lookup

    @staticmethod
    def _validate(b: torch.Tensor, h: torch.Tensor, r: torch.Tensor, o: torch.Tensor) -> None:
        for name, t in (("b", b), ("h", h), ("r", r), ("o", o)):
            check_finite(name, t)
        db = b[:, 1:] - b[:, :-1]
        if bool((db <= 0).any()):
            raise ValueError(
                "b: expected strictly increasing breakpoints, "
                f"got a non-positive step (min {float(db.min()):.3g})"
            )
        if bool((b[:, 0].abs() > _TOL).any()) or bool(((b[:, -1] - 1).abs() > _TOL).any()):
            raise ValueError("b: expected b_0 = 0 and b_N = 1 (the unit circle is the rim)")
        check_range("h", h, 0.0, what="heights")
        if bool((h[:, -1].abs() > _TOL).any()):
            raise ValueError(f"h: expected h_N = 0 at the rim, got max {float(h[:, -1].abs().max()):.3g}")
        if bool((h[:, 0] <= 0).any()):
            raise ValueError("h: expected h_0 > 0")
        check_range("r", r, 0.0, low_inclusive=False, what="r_x, r_y")
        alpha, _ = surface_lines(b, h)
        scale = h[:, :1].abs() + 1.0
        if bool((alpha > _TOL * scale).any()):
            raise ValueError("h: expected non-increasing heights (the surface is a dome)")
        if bool((alpha[:, 1:] > alpha[:, :-1] + _TOL * scale).any()):
            raise ValueError("h: expected a concave surface (slopes non-increasing from centre to rim)")

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_network(
        cls,
        params: torch.Tensor,
        *,
        r_range: tuple[float, float] = (0.5, 1.5),
        o_range: float = 1.0,
        slope_scale: float | None = None,
        min_width: float = 0.02,
        lookup: Lookup = "active",
    ) -> AxisymmetricCamera:
        """Build from camera-network outputs after the sigmoid.

        Args:
            params: ``(B, 2 N + 4)`` values in (0, 1): ``N`` segment widths, ``N`` slope increments,
                ``(r_x, r_y)``, ``(o_x, o_y)`` (the layout of docs/design.md §3).
            r_range: ``r = r_min + (r_max - r_min) * s``.
            o_range: ``o = o_range * (2 s - 1)``.
            slope_scale: slope magnitude per unit increment; ``None`` uses ``pi / N`` so that the
                mid-range output (all 0.5) is close to an equidistant 180-degree lens.
            min_width: floor added to every width before normalising (keeps segments apart).

        The construction guarantees the model's constraints for any input: ``b`` runs from 0 to 1
        (normalised cumulative widths), slope magnitudes are cumulative sums of positive increments
        (concave, non-increasing), ``h_N = 0`` and the height scale is free (docs/design.md §3).
        """
        dims = check_shape("params", params, ("B", "P"))
        if dims["P"] < 6 or (dims["P"] - 4) % 2:
            raise ValueError(f"params: expected (B, 2 N + 4) with N >= 1, got {tuple(params.shape)}")
        n = (dims["P"] - 4) // 2
        s_width, s_slope, s_r, s_o = params.split([n, n, 2, 2], dim=1)
        r_lo, r_hi = r_range
        if not 0 < r_lo < r_hi:
            raise ValueError(f"r_range: expected 0 < r_min < r_max, got {r_range}")
        if min_width <= 0:
            raise ValueError(f"min_width: expected > 0, got {min_width}")
        kappa = math.pi / n if slope_scale is None else slope_scale
        widths = s_width + min_width
        widths = widths / widths.sum(dim=1, keepdim=True)
        zero = params.new_zeros(params.shape[0], 1)
        b = torch.cat([zero, torch.cumsum(widths, dim=1)], dim=1)
        b = b / b[:, -1:]  # exact 1 at the rim despite rounding
        slopes = kappa * torch.cumsum(s_slope, dim=1)  # magnitudes, non-decreasing outward
        drops = slopes * widths  # h_{j-1} - h_j
        h = torch.cat([torch.flip(torch.cumsum(torch.flip(drops, [1]), dim=1), [1]), zero], dim=1)
        r = r_lo + (r_hi - r_lo) * s_r
        o = o_range * (2.0 * s_o - 1.0)
        return cls(b, h, r, o, lookup=lookup, validate=False)

    # ------------------------------------------------------------------ properties
    @property
    def batch_size(self) -> int:
        return int(self.b.shape[0])

    @property
    def num_segments(self) -> int:
        return int(self.b.shape[1]) - 1

    @property
    def dtype(self) -> torch.dtype:
        return self.b.dtype

    @property
    def device(self) -> torch.device:
        return self.b.device

    def with_lookup(self, lookup: Lookup) -> AxisymmetricCamera:
        return AxisymmetricCamera(self.b, self.h, self.r, self.o, lookup=lookup, validate=False)

    def to(self, *args, **kwargs) -> AxisymmetricCamera:
        t = [x.to(*args, **kwargs) for x in (self.b, self.h, self.r, self.o)]
        return AxisymmetricCamera(*t, lookup=self.lookup, validate=False)

    def __getitem__(self, index) -> AxisymmetricCamera:
        t = [x[index] for x in (self.b, self.h, self.r, self.o)]
        if t[0].dim() == 1:
            t = [x.unsqueeze(0) for x in t]
        return AxisymmetricCamera(*t, lookup=self.lookup, validate=False)

    def to_vector(self) -> torch.Tensor:
        """``(B, 2 (N + 1) + 4)``: ``b, h, r, o`` side by side (what :class:`~depth360.metrics.MeanCamera`
        averages; the mean of valid cameras is a valid camera)."""
        return torch.cat([self.b, self.h, self.r, self.o], dim=1)

    def from_vector(self, vector: torch.Tensor) -> AxisymmetricCamera:
        """A camera with this one's number of segments from ``(B, 2 (N + 1) + 4)`` values."""
        n1 = self.num_segments + 1
        check_shape("vector", vector, ("B", 2 * n1 + 4))
        b, h, r, o = vector.split([n1, n1, 2, 2], dim=1)
        return AxisymmetricCamera(b, h, r, o, lookup=self.lookup, validate=False)

    def mean(self) -> AxisymmetricCamera:
        """The mean camera of the batch (breakpoint-wise mean; stays concave and valid)."""
        t = [x.mean(dim=0, keepdim=True) for x in (self.b, self.h, self.r, self.o)]
        return AxisymmetricCamera(*t, lookup=self.lookup, validate=False)

    # ------------------------------------------------------------------ the surface
    def surface(self, w: torch.Tensor) -> torch.Tensor:
        """``w (B, P) -> z (B, P)`` clamped to ``[h_N, h_0]``."""
        z = surface_height(w, self.b, self.h, self.lookup)
        return torch.clamp(z, self.h[:, -1:], self.h[:, :1])

    def ray_angle(self, w: torch.Tensor) -> torch.Tensor:
        """Angle (radians) between the optical axis and the ray of radius ``w (B, P)``."""
        return torch.atan2(w, self.surface(w))

    # ------------------------------------------------------------------ the two maps
    def unproject_uv(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_uv(uv)
        xy = uv / self.r.unsqueeze(1) + self.o.unsqueeze(1)  # Part I
        w = _radius(xy)
        z = self.surface(w)  # Part II, eq. (min_back)
        # At the rim z -> 0 and the ray runs off to infinity; a floor at 1e-4 h_0 (89.99 degrees)
        # keeps out-of-view pixels finite, so masked losses never see inf * 0.
        ray_xy = xy / torch.maximum(z, _RIM_FLOOR * self.h[:, :1]).unsqueeze(-1)
        rays = torch.cat([ray_xy, torch.ones_like(z).unsqueeze(-1)], dim=-1)
        return rays, w <= self.b[:, -1:]

    def project_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_points(points)
        big_xy, big_z = points[..., :2], points[..., 2]
        tiny = torch.finfo(points.dtype).tiny ** 0.5
        front = big_z > self.min_depth
        z_safe = torch.where(front, big_z, torch.ones_like(big_z))
        # sqrt with a floor: finite gradient on the optical axis.
        big_w = torch.sqrt((big_xy * big_xy).sum(-1) + tiny * tiny)
        z = ray_height(big_w, z_safe, self.b, self.h, self.lookup)  # eq. (min_proj)
        z = torch.clamp(z, self.h[:, -1:], self.h[:, :1])
        xy = big_xy * (z / z_safe).unsqueeze(-1)  # (w / W) [X, Y]
        uv = (xy - self.o.unsqueeze(1)) * self.r.unsqueeze(1)  # Part I inverse
        w = _radius(xy)
        valid = front & (w <= self.b[:, -1:] + 1e-9) & in_image(uv)
        return uv, valid

    def __repr__(self) -> str:
        return f"AxisymmetricCamera(B={self.batch_size}, N_b={self.num_segments}, lookup={self.lookup!r})"
