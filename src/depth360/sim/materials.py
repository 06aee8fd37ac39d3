"""Materials and band-limited procedural textures.

Every surface point gets an albedo from its material and its surface coordinates in metres
(walls: distance along the wall and height; floors, ceilings and horizontal faces: x, y):

* a noise *tile*: four channels of periodic multi-scale noise (low-frequency blotches, mid-scale
  structure, colour variation, fine grain) made by shaping white noise in the Fourier domain. It is
  stored as a mip stack of Gaussian-blurred copies, so a single trilinear ``grid_sample`` returns
  the texture filtered to each sample's footprint on the surface (no aliasing at a distance, which
  would break multi-view photometric consistency);
* analytic patterns on top: floor tiles with grout lines, staggered wooden planks, ceiling grids, each
  with a per-tile or per-plank tint; lines are area-filtered to the same footprint.

Two samples of the tile at scales 7.37 apart (fine and coarse) hide its period.
The material table row layout is :data:`MAT_COLUMNS`.
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import torch
import torch.nn.functional as F

#: Columns of a material row.
MAT_COLUMNS = (
    "a_r a_g a_b b_r b_g b_b pattern size line_r line_g line_b texel contrast grain off_u off_v tint line_w"
).split()
PATTERN_NOISE, PATTERN_TILES, PATTERN_PLANKS, PATTERN_GRID = 0, 1, 2, 3

TILE_SIZE = 256
MIP_SIGMAS = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
COARSE_SCALE = 7.37


@dataclass(frozen=True)
class Palette:
    """A domain's look: colour ranges (HSV), lighting and texture contrast.

    Colour ranges are ``(hue_lo, hue_hi, sat_lo, sat_hi, val_lo, val_hi)`` in [0, 1] (linear albedo).
    """

    name: str
    wall: tuple[tuple[float, ...], ...]
    floor: tuple[tuple[float, ...], ...]
    ceiling: tuple[tuple[float, ...], ...]
    furniture: tuple[tuple[float, ...], ...]
    light_intensity: float
    light_kelvin: tuple[float, float]
    ambient: float
    contrast: float = 1.0
    tile_seed: int = 0
    floor_patterns: tuple[float, float, float] = (0.4, 0.3, 0.3)  # tiles, planks, carpet noise

    @staticmethod
    def for_domain(name: str, contrast: float = 1.0) -> Palette:
        if name == "sim":
            return Palette(
                "sim",
                wall=(
                    (0.0, 1.0, 0.02, 0.12, 0.55, 0.8),
                    (0.5, 0.65, 0.1, 0.3, 0.45, 0.7),
                    (0.05, 0.12, 0.2, 0.4, 0.5, 0.75),
                ),
                floor=(
                    (0.0, 1.0, 0.0, 0.08, 0.25, 0.55),
                    (0.05, 0.1, 0.3, 0.55, 0.3, 0.55),
                    (0.55, 0.65, 0.15, 0.35, 0.25, 0.45),
                ),
                ceiling=((0.0, 1.0, 0.0, 0.05, 0.7, 0.85),),
                furniture=(
                    (0.0, 1.0, 0.3, 0.7, 0.2, 0.7),
                    (0.05, 0.1, 0.4, 0.7, 0.2, 0.5),
                    (0.0, 1.0, 0.0, 0.1, 0.1, 0.8),
                ),
                light_intensity=2.2,
                light_kelvin=(4800.0, 6500.0),
                ambient=0.42,
                contrast=contrast,
                tile_seed=11,
            )
        if name == "real":
            return Palette(
                "real",
                wall=(
                    (0.08, 0.14, 0.08, 0.25, 0.5, 0.78),
                    (0.0, 1.0, 0.0, 0.06, 0.6, 0.85),
                    (0.3, 0.45, 0.08, 0.2, 0.45, 0.7),
                ),
                floor=(
                    (0.06, 0.11, 0.25, 0.6, 0.2, 0.5),
                    (0.0, 1.0, 0.0, 0.06, 0.35, 0.6),
                    (0.6, 0.72, 0.1, 0.3, 0.15, 0.35),
                ),
                ceiling=((0.08, 0.14, 0.0, 0.08, 0.65, 0.85),),
                furniture=(
                    (0.05, 0.12, 0.3, 0.6, 0.15, 0.55),
                    (0.0, 1.0, 0.0, 0.08, 0.1, 0.6),
                    (0.55, 0.7, 0.2, 0.5, 0.2, 0.5),
                ),
                light_intensity=2.6,
                light_kelvin=(2900.0, 4200.0),
                ambient=0.34,
                contrast=1.25 * contrast,
                tile_seed=23,
                floor_patterns=(0.45, 0.35, 0.2),
            )
        raise ValueError(f"domain: expected 'sim' or 'real', got {name!r}")

    def light_colour(self, rng: np.random.Generator) -> tuple[float, float, float]:
        return kelvin_to_rgb(float(rng.uniform(*self.light_kelvin)))


def kelvin_to_rgb(kelvin: float) -> tuple[float, float, float]:
    """Approximate blackbody colour, normalised to unit mean (linear RGB)."""
    t = kelvin / 100.0
    r = 1.0 if t <= 66 else min(1.0, 1.292936 * (t - 60) ** -0.1332047592)
    g = 0.3900815787 * math.log(t) - 0.6318414437 if t <= 66 else 1.129890861 * (t - 60) ** -0.0755148492
    b = 1.0 if t >= 66 else (0.0 if t <= 19 else 0.5432067891 * math.log(t - 10) - 1.19625408914)
    rgb = np.clip([r, g, b], 0.05, 1.0) ** 2.2
    rgb = rgb / rgb.mean()
    return float(rgb[0]), float(rgb[1]), float(rgb[2])


def _hsv(rng: np.random.Generator, ranges: tuple[tuple[float, ...], ...]) -> np.ndarray:
    r = ranges[int(rng.integers(len(ranges)))]
    h, s, v = rng.uniform(r[0], r[1]), rng.uniform(r[2], r[3]), rng.uniform(r[4], r[5])
    return np.asarray(colorsys.hsv_to_rgb(h, s, v))


def _material(
    rng: np.random.Generator,
    colour: np.ndarray,
    *,
    pattern: int,
    size: float,
    contrast: float,
    texel: float,
    grain: float,
    line_w: float = 0.006,
    tint: float = 0.08,
) -> list[float]:
    # ``contrast`` (the palette's, times the material's) scales every texture detail: noise, grain,
    # tile tints and lines; 0 leaves flat colours.
    strength = min(1.0, contrast)
    spread = rng.uniform(0.25, 0.5) * strength
    a = np.clip(colour * (1.0 - spread * 0.6), 0.02, 0.95)
    b = np.clip(colour * (1.0 + spread * 0.4) + strength * rng.uniform(-0.05, 0.05, 3), 0.02, 0.95)
    line = (
        np.clip(colour * rng.uniform(0.35, 0.7), 0.02, 0.9)
        if pattern != PATTERN_GRID
        else np.clip(colour * 0.75, 0, 1)
    )
    line = colour + (line - colour) * strength
    off = rng.uniform(0, TILE_SIZE, 2)
    return [
        *a,
        *b,
        float(pattern),
        size,
        *line,
        texel,
        contrast,
        grain * strength,
        off[0],
        off[1],
        tint * strength,
        line_w,
    ]


def make_materials(
    rng: np.random.Generator, palette: Palette, n_rooms: int, n_objects: int
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Material table ``(M, len(MAT_COLUMNS))``, per-room ``(floor, wall, ceiling)`` indices
    ``(n_rooms, 3)`` and one material per object (furniture, pillars) ``(n_objects,)``."""
    rows: list[list[float]] = []
    room_mats = np.zeros((n_rooms, 3), dtype=np.int64)
    c = palette.contrast
    for r in range(n_rooms):
        kind = rng.choice([PATTERN_TILES, PATTERN_PLANKS, PATTERN_NOISE], p=list(palette.floor_patterns))
        if kind == PATTERN_TILES:
            floor = _material(
                rng,
                _hsv(rng, palette.floor),
                pattern=kind,
                size=float(rng.choice([0.3, 0.4, 0.5, 0.6])),
                contrast=0.8 * c,
                texel=0.01,
                grain=0.4,
            )
        elif kind == PATTERN_PLANKS:
            floor = _material(
                rng,
                _hsv(rng, palette.floor),
                pattern=kind,
                size=float(rng.uniform(0.14, 0.24)),
                contrast=0.9 * c,
                texel=0.008,
                grain=0.5,
                line_w=0.004,
                tint=0.14,
            )
        else:
            floor = _material(
                rng,
                _hsv(rng, palette.floor),
                pattern=kind,
                size=1.0,
                contrast=1.2 * c,
                texel=0.012,
                grain=1.0,
            )
        wall = _material(
            rng,
            _hsv(rng, palette.wall),
            pattern=PATTERN_NOISE,
            size=1.0,
            contrast=1.1 * c,
            texel=float(rng.uniform(0.01, 0.02)),
            grain=0.5,
        )
        grid = rng.random() < 0.6
        ceiling = _material(
            rng,
            _hsv(rng, palette.ceiling),
            pattern=PATTERN_GRID if grid else PATTERN_NOISE,
            size=0.6,
            contrast=0.7 * c,
            texel=0.012,
            grain=0.3,
            line_w=0.02,
            tint=0.04,
        )
        room_mats[r] = [len(rows), len(rows) + 1, len(rows) + 2]
        rows += [floor, wall, ceiling]
    obj = np.zeros(n_objects, dtype=np.int64)
    for i in range(n_objects):
        obj[i] = len(rows)
        rows.append(
            _material(
                rng,
                _hsv(rng, palette.furniture),
                pattern=PATTERN_NOISE,
                size=1.0,
                contrast=1.2 * c,
                texel=float(rng.uniform(0.006, 0.015)),
                grain=0.6,
            )
        )
    return torch.tensor(rows, dtype=torch.float32), room_mats, obj


# ------------------------------------------------------------------------------------ the tile


@dataclass(frozen=True)
class NoiseTile:
    """Two mip atlases of periodic noise, ``(1, 2, N + 2, L * (N + 2))`` float32 each.

    Level ``l`` (blurred by ``MIP_SIGMAS[l]`` texels) occupies columns ``l (N + 2) ... (l + 1)(N + 2)``,
    wrap-padded by one texel so that bilinear lookups never bleed into the next level (a 2D atlas is
    several times faster to sample on CPU than a 3D mip volume). ``fine`` holds the mid-scale structure
    (wavelengths 4-64 texels, 1/f) and a fine grain (2-8); ``coarse`` (sampled 7.37x larger)
    low-frequency blotches (32-256) and colour variation (16-128). Level 0 has unit standard deviation.
    """

    fine: torch.Tensor
    coarse: torch.Tensor

    @property
    def size(self) -> int:
        return self.fine.shape[2] - 2

    @property
    def levels(self) -> int:
        return self.fine.shape[3] // self.fine.shape[2]


@lru_cache(maxsize=8)
def noise_tile(seed: int, size: int = TILE_SIZE) -> NoiseTile:
    """The noise tile of a palette (deterministic in ``seed``; cached)."""
    rng = np.random.default_rng(seed)
    f = np.fft.fftfreq(size)
    fr = np.sqrt(f[:, None] ** 2 + f[None, :] ** 2)
    fr[0, 0] = 1.0
    wl = 1.0 / fr
    spectra = []
    for lo, hi in ((4, 64), (2, 8), (32, 256), (16, 128)):
        white = np.fft.fft2(rng.standard_normal((size, size)))
        shape = wl * np.exp(-((lo / wl) ** 4)) * ((1.0 - np.exp(-((hi / wl) ** 4))) if hi < size else 1.0)
        shape[0, 0] = 0.0
        spectra.append(white * shape)
    levels = []
    for sigma in MIP_SIGMAS:
        blur = np.exp(-2.0 * (math.pi * sigma) ** 2 * fr**2)
        blur[0, 0] = 1.0
        levels.append([np.real(np.fft.ifft2(s * blur)) for s in spectra])
    out = np.asarray(levels)  # (L, C, size, size)
    out /= out[0].reshape(4, -1).std(axis=1)[None, :, None, None]
    out = np.pad(out, ((0, 0), (0, 0), (1, 1), (1, 1)), mode="wrap")  # (L, C, N + 2, N + 2)
    atlas = np.concatenate(list(out), axis=-1)[None].astype(np.float32)  # (1, C, N + 2, L (N + 2))
    return NoiseTile(torch.from_numpy(atlas[:, :2].copy()), torch.from_numpy(atlas[:, 2:].copy()))


def sample_tile(atlas: torch.Tensor, coords: torch.Tensor, level: torch.Tensor) -> torch.Tensor:
    """Trilinear lookup (bilinear in two mip levels, blended) of a :class:`NoiseTile` atlas.

    Args:
        atlas: ``(1, C, N + 2, L (N + 2))``.
        coords: ``(P, 2)`` texel coordinates (any real values; the tile wraps).
        level: ``(P,)`` continuous mip level in ``[0, L - 1]``.

    Returns:
        ``(P, C)`` noise values.
    """
    cell = atlas.shape[2]
    n, n_lev = cell - 2, atlas.shape[3] // cell
    c = torch.remainder(coords, n)
    l0 = level.floor().clamp_(0, n_lev - 1)
    l1 = (l0 + 1).clamp_(max=n_lev - 1)
    w = (level - l0).unsqueeze(-1)
    # Texel i of level l sits at atlas column l (n + 2) + i + 1, whose centre is at normalised
    # x = 2 (column + 0.5) / width - 1 (align_corners=False).
    y = c[:, 1].mul(2.0 / cell).add_(3.0 / cell - 1.0)
    width = atlas.shape[3]
    x0 = (c[:, 0] + l0 * cell).mul_(2.0 / width).add_(3.0 / width - 1.0)
    x1 = (c[:, 0] + l1 * cell).mul_(2.0 / width).add_(3.0 / width - 1.0)
    grid = torch.stack([torch.cat([x0, x1]), torch.cat([y, y])], -1).view(1, 1, -1, 2)
    out = (
        F.grid_sample(atlas, grid, mode="bilinear", padding_mode="border", align_corners=False)
        .view(atlas.shape[1], -1)
        .T
    )
    p = coords.shape[0]
    return torch.lerp(out[:p], out[p:], w)


def _hash2(ix: torch.Tensor, iy: torch.Tensor, salt: int) -> torch.Tensor:
    """Integer lattice hash -> uniform values in [0, 1) (deterministic, platform independent)."""
    mask = 0xFFFFFFFF
    h = (ix * 374761393 + iy * 668265263 + salt * 69069) & mask
    h = ((h ^ (h >> 13)) * 1274126177) & mask
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF).to(torch.float32) / float(0x1000000)


def _line_cover(
    x: torch.Tensor, period: torch.Tensor, width: torch.Tensor, foot: torch.Tensor
) -> torch.Tensor:
    """Area-filtered coverage of lines of ``width`` every ``period`` (a triangle of the footprint's width)."""
    d = (torch.remainder(x / period + 0.5, 1.0) - 0.5).abs() * period
    w_eff = torch.maximum(width, foot)
    return (width / w_eff) * (1.0 - d / w_eff).clamp(0.0, 1.0)


def shade_albedo(
    materials: torch.Tensor, mat: torch.Tensor, uv: torch.Tensor, footprint: torch.Tensor, tile: NoiseTile
) -> torch.Tensor:
    """Albedo of surface samples.

    Args:
        materials: ``(M, F)`` material table.
        mat: ``(P,)`` material index per sample.
        uv: ``(P, 2)`` surface coordinates in metres.
        footprint: ``(P,)`` sample footprint on the surface in metres (filter width).
        tile: the palette's :class:`NoiseTile`.

    Returns:
        ``(P, 3)`` linear albedo in [0, 1].
    """
    cols = materials.T.contiguous()  # (F, M): a small table; its rows are gathered with take

    def col(j: int) -> torch.Tensor:
        return cols[j].take(mat)

    a, b = torch.stack([col(0), col(1), col(2)], -1), torch.stack([col(3), col(4), col(5)], -1)
    texel, contrast, grain = col(11), col(12), col(13)
    off_u, off_v = col(14), col(15)
    n_lev = tile.levels
    u, v = uv[:, 0] / texel, uv[:, 1] / texel
    fine = torch.stack([u + off_u, v + off_v], -1)
    coarse = torch.stack([u / COARSE_SCALE + off_v, v / COARSE_SCALE + off_u], -1)
    # Blur sigma ~ half the footprint (in texels); level l has sigma 2^(l - 1).
    lev = torch.log2((footprint / texel).mul_(0.5).clamp_min_(0.5)).add_(1.0)
    nf = sample_tile(tile.fine, fine, lev.clamp(0.0, n_lev - 1.0))
    nc = sample_tile(tile.coarse, coarse, (lev - math.log2(COARSE_SCALE)).clamp_(0.0, n_lev - 1.0))
    t = (0.5 + contrast * (0.22 * nf[:, 0] + 0.2 * nc[:, 0])).clamp_(0.0, 1.0)
    albedo = torch.addcmul(a, b - a, t.unsqueeze(-1))
    albedo = albedo * ((1.0 + 0.12 * grain * nf[:, 1]) * (1.0 + 0.06 * contrast * nc[:, 1])).unsqueeze(-1)

    patterned = (col(6) != PATTERN_NOISE).nonzero().squeeze(1)
    if patterned.numel():
        mp = materials.index_select(0, mat.index_select(0, patterned))
        albedo = albedo.index_copy(
            0,
            patterned,
            _patterns(
                uv.index_select(0, patterned),
                mp,
                footprint.index_select(0, patterned),
                albedo.index_select(0, patterned),
            ),
        )
    return albedo.clamp_(0.0, 1.0)


def _patterns(uv: torch.Tensor, m: torch.Tensor, foot: torch.Tensor, albedo: torch.Tensor) -> torch.Tensor:
    """Tiles, planks and ceiling grids over the noise albedo (all ``(P, ...)``, ``m`` material rows)."""
    u, v = uv[:, 0], uv[:, 1]
    size, line_w, tint_amp, line_col = m[:, 7], m[:, 17], m[:, 16], m[:, 8:11]
    planks = m[:, 6] == PATTERN_PLANKS
    row = torch.floor(v / size).long()
    plank_len = 6.0 * size
    shift = torch.where(planks, _hash2(row, torch.full_like(row, 7), 3) * plank_len, 0.0)
    cell_u = torch.where(planks, plank_len, size)
    col = torch.floor((u + shift) / cell_u).long()
    # Per-tile tint, faded out once tiles shrink below a few footprints (it would alias).
    fade = (size / (4.0 * foot)).clamp_(0.0, 1.0)
    tint = 1.0 + tint_amp * fade * (2.0 * _hash2(col, row, 11) - 1.0)
    lines = torch.maximum(
        _line_cover(u + shift, cell_u, line_w, foot), _line_cover(v, size, line_w, foot)
    ).unsqueeze(-1)
    return albedo * tint.unsqueeze(-1) * (1.0 - lines) + line_col * lines
