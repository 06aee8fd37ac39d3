"""Calibrated (exact) lens models: the ground truth the learnable model is measured against.

A :class:`Lens` is a central, radially symmetric lens described in Depth360's normalised image
coordinates ``(u, v)`` in [-1, 1]::

    rho = sqrt(((u - cx) / fx)^2 + ((v - cy) / fy)^2),     rho = g(theta)

where ``theta`` is the angle between the ray and the optical axis and ``g`` is the family's
radial mapping in focal units:

===============  ==========================================  =========================
family           g(theta)                                    theta range
===============  ==========================================  =========================
equidistant      theta                                       any
equisolid        2 sin(theta / 2)                            < 180 deg
stereographic    2 tan(theta / 2)                            < 180 deg
orthographic     sin(theta)                                  <= 90 deg
pinhole          tan(theta)                                  < 90 deg
kannala_brandt   theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8)  monotone part
===============  ==========================================  =========================

``kannala_brandt`` with four coefficients is exactly OpenCV's ``cv2.fisheye`` model. The lens sees
rays up to ``fov / 2`` (the image circle); :meth:`Lens.unproject` marks other pixels invalid.

Pixel-unit intrinsics follow OpenCV: pixel centres at integer coordinates, so column ``i`` of a
``W``-wide image is ``u = (2 (i + 0.5)) / W - 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

FAMILIES = ("equidistant", "equisolid", "stereographic", "orthographic", "pinhole", "kannala_brandt")

# Largest ray angle each family's mapping is defined and strictly increasing for.
_FAMILY_MAX_THETA = {
    "equidistant": math.inf,
    "equisolid": math.pi,
    "stereographic": math.pi,
    "orthographic": math.pi / 2,
    "pinhole": math.pi / 2,
}


def pixels_to_normalised_K(
    K: torch.Tensor | list, height: int, width: int
) -> tuple[float, float, float, float]:
    """OpenCV pixel intrinsics ``K (3, 3)`` -> normalised ``(fx, fy, cx, cy)``."""
    K = torch.as_tensor(K, dtype=torch.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected shape (3, 3), got {tuple(K.shape)}")
    fx, fy = 2.0 * float(K[0, 0]) / width, 2.0 * float(K[1, 1]) / height
    cx, cy = 2.0 * (float(K[0, 2]) + 0.5) / width - 1.0, 2.0 * (float(K[1, 2]) + 0.5) / height - 1.0
    return fx, fy, cx, cy


def normalised_to_pixel_K(
    fx: float, fy: float, cx: float, cy: float, height: int, width: int
) -> torch.Tensor:
    """Inverse of :func:`pixels_to_normalised_K`: ``(3, 3)`` float64 OpenCV matrix."""
    return torch.tensor(
        [
            [fx * width / 2.0, 0.0, (cx + 1.0) * width / 2.0 - 0.5],
            [0.0, fy * height / 2.0, (cy + 1.0) * height / 2.0 - 0.5],
            [0.0, 0.0, 1.0],
        ],
        dtype=torch.float64,
    )


def _kb_derivative(theta: torch.Tensor, k: tuple[float, ...]) -> torch.Tensor:
    t2 = theta * theta
    k1, k2, k3, k4 = k
    return 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))


def kannala_brandt_monotone_limit(k: tuple[float, ...]) -> float:
    """Largest theta (radians, <= pi) up to which the KB polynomial with coefficients ``k`` increases."""
    t = torch.linspace(0.0, math.pi, 20001, dtype=torch.float64)
    bad = (_kb_derivative(t, tuple(k)) <= 0).nonzero()
    return math.pi if bad.numel() == 0 else float(t[int(bad[0])])


@dataclass(frozen=True)
class Lens:
    """An exact lens: family, normalised intrinsics and field of view.

    Attributes:
        family: one of :data:`FAMILIES`.
        fx, fy: focal lengths in normalised image units (2 / image size per pixel).
        cx, cy: principal point in normalised image coordinates (0 = image centre).
        fov_deg: full field of view of the image circle in degrees (> 0).
        k: the four Kannala-Brandt / OpenCV-fisheye coefficients (``kannala_brandt`` only).
    """

    family: str
    fx: float
    fy: float
    cx: float = 0.0
    cy: float = 0.0
    fov_deg: float = 180.0
    k: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"family: expected one of {FAMILIES}, got {self.family!r}")
        for name in ("fx", "fy", "cx", "cy", "fov_deg"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite number, got {value!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"fx, fy: expected positive focal lengths, got {self.fx}, {self.fy}")
        if not 0 < self.fov_deg < 360:
            raise ValueError(f"fov_deg: expected 0 < fov < 360, got {self.fov_deg}")
        if self.family == "kannala_brandt":
            if len(self.k) != 4 or not all(math.isfinite(c) for c in self.k):
                raise ValueError(f"k: expected 4 finite Kannala-Brandt coefficients, got {self.k!r}")
        elif self.k:
            raise ValueError(
                f"k: only kannala_brandt lenses take coefficients, got {self.k!r} for {self.family}"
            )
        limit = self.family_max_theta
        if self.half_fov > limit + 1e-12:
            raise ValueError(
                f"fov_deg: a {self.family} lens is defined up to {2 * math.degrees(limit):.1f} deg, "
                f"got {self.fov_deg}"
            )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_fov(
        cls,
        family: str,
        fov_deg: float = 180.0,
        *,
        circle_radius: float = 1.0,
        center: tuple[float, float] = (0.0, 0.0),
        aspect: float = 1.0,
        k: tuple[float, ...] = (),
    ) -> Lens:
        """A lens whose image circle (``fov / 2``) has radius ``circle_radius`` along u.

        ``aspect = fy / fx`` (1 for square pixels on a square crop).
        """
        if circle_radius <= 0 or aspect <= 0:
            raise ValueError(f"circle_radius, aspect: expected positive, got {circle_radius}, {aspect}")
        probe = cls(family, 1.0, 1.0, fov_deg=fov_deg, k=k)
        rho_max = float(probe.rho(torch.tensor(probe.half_fov, dtype=torch.float64)))
        if not math.isfinite(rho_max) or rho_max <= 0:
            raise ValueError(f"fov_deg: the {family} image circle of {fov_deg} deg is unbounded")
        fx = circle_radius / rho_max
        return cls(family, fx, fx * aspect, center[0], center[1], fov_deg, tuple(k))

    @classmethod
    def pinhole_from_K(cls, K: torch.Tensor | list, height: int, width: int) -> Lens:
        """Pinhole lens from OpenCV pixel intrinsics of an ``height x width`` image."""
        fx, fy, cx, cy = pixels_to_normalised_K(K, height, width)
        lens = cls("pinhole", fx, fy, cx, cy, fov_deg=179.0)
        corner = lens.max_image_theta()
        return cls("pinhole", fx, fy, cx, cy, fov_deg=min(179.0, 2 * math.degrees(corner) + 1e-6))

    @classmethod
    def opencv_fisheye(
        cls, K: torch.Tensor | list, D: torch.Tensor | list, height: int, width: int, fov_deg: float = 180.0
    ) -> Lens:
        """OpenCV fisheye (``cv2.fisheye``) intrinsics ``K (3, 3)`` and ``D (4,)`` in pixels."""
        d = [float(x) for x in torch.as_tensor(D, dtype=torch.float64).reshape(-1)]
        if len(d) != 4:
            raise ValueError(f"D: expected 4 fisheye coefficients, got {len(d)}")
        fx, fy, cx, cy = pixels_to_normalised_K(K, height, width)
        return cls("kannala_brandt", fx, fy, cx, cy, fov_deg=fov_deg, k=tuple(d))

    # ------------------------------------------------------------------ radial mapping
    @property
    def half_fov(self) -> float:
        return math.radians(self.fov_deg) / 2.0

    @property
    def family_max_theta(self) -> float:
        if self.family == "kannala_brandt":
            return self._kb_monotone_limit()
        return _FAMILY_MAX_THETA[self.family]

    def rho(self, theta: torch.Tensor) -> torch.Tensor:
        """Radial image distance in focal units for ray angle ``theta`` (radians)."""
        f = self.family
        if f == "equidistant":
            return theta
        if f == "equisolid":
            return 2.0 * torch.sin(theta / 2.0)
        if f == "stereographic":
            return 2.0 * torch.tan(theta / 2.0)
        if f == "orthographic":
            return torch.sin(theta)
        if f == "pinhole":
            return torch.tan(theta)
        t2 = theta * theta
        k1, k2, k3, k4 = self.k
        return theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))))

    def theta(self, rho: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Inverse mapping: ray angle for radial distance ``rho``; returns ``(theta, defined)``."""
        f = self.family
        if f == "equidistant":
            return rho, torch.ones_like(rho, dtype=torch.bool)
        if f == "equisolid":
            ok = rho <= 2.0
            return 2.0 * torch.asin((rho / 2.0).clamp(max=1.0)), ok
        if f == "stereographic":
            return 2.0 * torch.atan(rho / 2.0), torch.ones_like(rho, dtype=torch.bool)
        if f == "orthographic":
            ok = rho <= 1.0
            return torch.asin(rho.clamp(max=1.0)), ok
        if f == "pinhole":
            return torch.atan(rho), torch.ones_like(rho, dtype=torch.bool)
        return self._kb_theta(rho)

    def _kb_derivative(self, theta: torch.Tensor) -> torch.Tensor:
        return _kb_derivative(theta, self.k)

    def _kb_monotone_limit(self) -> float:
        return kannala_brandt_monotone_limit(self.k)

    def _kb_theta(self, rho: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        # Newton on g(theta) = rho, started from theta = rho, as cv2.fisheye.undistortPoints does.
        limit = self.family_max_theta
        theta = rho.clamp(max=limit)
        for _ in range(30):
            step = (self.rho(theta) - rho) / self._kb_derivative(theta).clamp_min(1e-9)
            theta = (theta - step).clamp(0.0, limit)
        ok = (self.rho(theta) - rho).abs() <= 1e-7 * (1.0 + rho.abs())
        return theta, ok

    # ------------------------------------------------------------------ pixels <-> rays
    def unproject(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Unit rays of normalised coordinates.

        Args:
            uv: ``(..., 2)`` normalised image coordinates.

        Returns:
            rays ``(..., 3)`` unit vectors and valid ``(...)`` bool (inside the image circle).
        """
        a = (uv[..., 0] - self.cx) / self.fx
        b = (uv[..., 1] - self.cy) / self.fy
        rho = torch.sqrt(a * a + b * b)
        theta, ok = self.theta(rho)
        safe = rho.clamp_min(1e-300 if rho.dtype == torch.float64 else 1e-30)
        s = torch.where(rho > 0, torch.sin(theta) / safe, torch.ones_like(rho))
        rays = torch.stack([a * s, b * s, torch.cos(theta)], dim=-1)
        valid = ok & (theta <= self.half_fov + 1e-9)
        return rays, valid

    def project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``points (..., 3) -> uv (..., 2), valid (...)`` (inside the image circle and the image)."""
        x, y, z = points.unbind(-1)
        r = torch.sqrt(x * x + y * y)
        theta = torch.atan2(r, z)
        rho = self.rho(theta.clamp(max=min(self.family_max_theta, math.pi)))
        safe = r.clamp_min(1e-300 if r.dtype == torch.float64 else 1e-30)
        scale = torch.where(r > 0, rho / safe, torch.zeros_like(r))
        uv = torch.stack([self.cx + self.fx * x * scale, self.cy + self.fy * y * scale], dim=-1)
        valid = (theta <= self.half_fov + 1e-9) & (uv[..., 0].abs() <= 1) & (uv[..., 1].abs() <= 1)
        return uv, valid

    def max_image_theta(self) -> float:
        """Largest ray angle seen inside the image square (corners included)."""
        corners = torch.tensor([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]], dtype=torch.float64)
        edges = torch.linspace(-1, 1, 201, dtype=torch.float64)
        ones = torch.ones_like(edges)
        border = torch.cat(
            [
                corners,
                torch.stack([edges, ones], -1),
                torch.stack([edges, -ones], -1),
                torch.stack([ones, edges], -1),
                torch.stack([-ones, edges], -1),
            ]
        )
        a = (border[:, 0] - self.cx) / self.fx
        b = (border[:, 1] - self.cy) / self.fy
        theta, ok = self.theta(torch.sqrt(a * a + b * b))
        theta = torch.where(ok, theta, torch.full_like(theta, self.family_max_theta))
        return float(theta.max())

    def to_dict(self) -> dict:
        return {
            "family": self.family,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "fov_deg": self.fov_deg,
            "k": list(self.k),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Lens:
        missing = {"family", "fx", "fy"} - set(data)
        if missing:
            raise ValueError(
                f"lens: missing field(s) {sorted(missing)}; expected family, fx, fy[, cx, cy, fov_deg, k]"
            )
        return cls(
            str(data["family"]),
            float(data["fx"]),
            float(data["fy"]),
            float(data.get("cx", 0.0)),
            float(data.get("cy", 0.0)),
            float(data.get("fov_deg", 180.0)),
            tuple(float(c) for c in data.get("k", ())),
        )


def lenses_from_camera_json(data: dict | None, n_lenses: int) -> list[Lens] | None:
    """The lenses of a dataset's ``camera.json`` (``{"lenses": {name: {"lens": {...}}}}``): front and
    back for two lenses, the first listed for one; None when it names none or cannot be read."""
    if not data or "lenses" not in data:
        return None
    names = ("front", "back")[:n_lenses] if n_lenses == 2 else tuple(data["lenses"])[:1]
    try:
        return [Lens.from_dict(data["lenses"][n]["lens"]) for n in names]
    except (KeyError, TypeError, ValueError):
        return None
