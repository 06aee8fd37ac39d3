"""Camera effects of the ``real`` domain: exposure drift, white balance, vignetting, noise, JPEG.

Exposure, white balance and vignetting scale the *radiance* (as light reaching the sensor would);
the tone curve follows, then signal-dependent noise and 8-bit quantisation; JPEG compression happens
when the image is written. All randomness comes from a per-run ``numpy`` generator, so a run is
reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from depth360.cameras import Lens, pixel_grid


@dataclass(frozen=True)
class Sensor:
    """Sensor model parameters (see ``conf/sim/config.yaml``, ``domains.real.sensor``)."""

    shot_noise: float = 0.012
    read_noise: float = 0.004
    vignetting: float = 0.35
    exposure_jitter: float = 0.08
    white_balance: float = 0.04
    jpeg_quality: int = 88

    def validate(self, prefix: str = "sensor") -> None:
        if not 0.0 <= self.vignetting < 1.0:
            raise ValueError(f"{prefix}.vignetting: expected 0 <= vignetting < 1, got {self.vignetting}")


def vignette(lenses: tuple[Lens, ...], size: int, strength: float) -> torch.Tensor:
    """``(size, len(lenses) * size)`` relative illumination ``1 - strength * (theta / theta_max)^2``."""
    maps = []
    for lens in lenses:
        rays, valid = lens.unproject(pixel_grid(size, size, dtype=torch.float64))
        theta = torch.acos(rays[..., 2].clamp(-1, 1))
        falloff = 1.0 - strength * (theta / lens.half_fov).clamp(0, 1) ** 2
        maps.append(torch.where(valid, falloff, torch.zeros_like(falloff)).float())
    return torch.cat(maps, dim=1)


class SensorRun:
    """The sensor of one run: a white balance and a slowly drifting exposure, frame after frame."""

    def __init__(self, sensor: Sensor, vignette_map: torch.Tensor, seed: int) -> None:
        self.sensor = sensor
        self.vignette = vignette_map
        self.rng = np.random.default_rng([seed, 0x5E45])
        self.wb = torch.from_numpy(np.exp(self.rng.normal(0.0, sensor.white_balance, 3))).float()
        self.log_gain = 0.0

    def capture(self, radiance: torch.Tensor, exposure: float) -> np.ndarray:
        """``(H, W, 3)`` linear radiance -> ``(H, W, 3)`` uint8 RGB."""
        s = self.sensor
        # Auto-exposure drift: a mean-reverting random walk of the log gain.
        self.log_gain = 0.8 * self.log_gain + float(
            self.rng.normal(0.0, s.exposure_jitter * math.sqrt(1 - 0.8**2))
        )
        lit = radiance * (self.wb * math.exp(self.log_gain)) * self.vignette.unsqueeze(-1)
        img = 1.0 - torch.exp(-exposure * lit)
        noise = torch.from_numpy(self.rng.standard_normal(img.shape).astype(np.float32))
        img = img + noise * torch.sqrt(s.shot_noise**2 * img + s.read_noise**2)
        return to_uint8(img)


def to_uint8(img: torch.Tensor) -> np.ndarray:
    """``[0, 1]`` float image -> uint8 (rounded, clipped)."""
    return (img.clamp(0.0, 1.0) * 255.0 + 0.5).to(torch.uint8).numpy()
