"""Shading and the dual-fisheye renderer.

Shading is Lambertian and view-independent everywhere except on the floor: a point's radiance is
``albedo * (ambient + sum of its room's ceiling lights) + emission`` (light panels emit), with no
shadows, so a surface point has the same colour from every viewpoint -- what multi-view photometric
losses assume. The floor is a mirror blended with its texture: its radiance is
``(1 - k) * diffuse + k * (radiance seen along the mirrored ray)``, ``k`` the reflection strength,
which puts the ceiling lights (and the scene) into the floor -- the artefact the paper's floor
losses exist for. A mirrored ray is the camera ray reflected through ``z = 0``: it shares the
camera's floor-plan position, so it reuses the same azimuth culling (``trace.build_sectors``).

Geometry is traced at ``ss x ss`` sub-samples per pixel (shading is adaptive, see
:class:`FisheyeRenderer`); depth and the floor mask come from an extra ray through each pixel
*centre* (the ray ``Lens.unproject`` gives for the pixel), so back-projecting the stored depth
through the true lens lands exactly on the surface the pixel centre sees.

The kernels avoid ``torch.where`` / ``masked_fill`` / comparisons on large tensors where float
arithmetic does the same (0/1 masks from ``sign``), and gather table columns with ``take``: on CPU
those are many times cheaper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from depth360.sim.materials import NoiseTile, shade_albedo
from depth360.sim.robot import RigRays
from depth360.sim.scene import Scene
from depth360.sim.trace import (
    KIND_CEILING,
    KIND_FLOOR,
    KIND_NONE,
    KIND_RECT,
    KIND_WALL,
    Hit,
    Sectors,
    azimuth_sector,
    build_sector_pair,
    trace,
)

#: Emitted radiance of a light panel per unit of light intensity.
PANEL_RADIANCE = 1.8
#: Softening (m^2) of the inverse-square falloff near a light.
_FALLOFF_SOFT = 0.15


@dataclass(frozen=True)
class Shading:
    """Renderer settings.

    Attributes:
        reflection: floor mirror strength ``k`` in [0, 1] (0 turns reflections off).
        exposure: tone curve ``1 - exp(-exposure * radiance)``.
        sectors: azimuth sectors of the culling.
        body_albedo: the robot body's albedo.
    """

    reflection: float = 0.3
    exposure: float = 1.6
    sectors: int = 720
    body_albedo: float = 0.06

    def validate(self, prefix: str = "render") -> None:
        if not 0.0 <= self.reflection <= 1.0:
            raise ValueError(f"{prefix}.reflection: expected a strength in [0, 1], got {self.reflection}")
        if not self.exposure > 0:
            raise ValueError(f"{prefix}.exposure: expected > 0, got {self.exposure}")
        if not 16 <= self.sectors <= 8192:
            raise ValueError(f"{prefix}.sectors: expected 16 <= sectors <= 8192, got {self.sectors}")


@dataclass
class Surface:
    """Surface attributes of hits ``(P, ...)``: position, normal, texture coords, material, room."""

    p: torch.Tensor
    n: torch.Tensor
    uv: torch.Tensor
    mat: torch.Tensor
    room: torch.Tensor


def _is(kind: torch.Tensor, value: int) -> torch.Tensor:
    """``(P,)`` 1.0 where ``kind == value`` else 0.0 (float arithmetic; CPU ``==``/``where`` are slow)."""
    return 1.0 - torch.sign((kind - value).abs())


def surface(scene: Scene, origin: torch.Tensor, dirs: torch.Tensor, hit: Hit) -> Surface:
    """Surface attributes of ``hit`` for rays ``dirs (P, 3)`` from ``origin (3,)``."""
    t = hit.t.nan_to_num(0.0, posinf=0.0)
    p = origin + t.unsqueeze(-1) * dirs
    kind = hit.kind.float()
    wall, rect, floor, ceil = (
        _is(kind, KIND_WALL),
        _is(kind, KIND_RECT),
        _is(kind, KIND_FLOOR),
        _is(kind, KIND_CEILING),
    )
    idx = hit.index.clamp(min=0)
    iw, ir = idx * wall.long(), idx * rect.long()  # valid indices into either table
    seg, rct = scene.segment_cols, scene.rect_cols
    nz = floor - ceil + rect * rct[7].take(ir)
    n = torch.stack([wall * seg[4].take(iw), wall * seg[5].take(iw), nz], -1)
    px, py = p[:, 0], p[:, 1]
    u = px + wall * (hit.s * seg[8].take(iw) + seg[9].take(iw) - px)
    v = py + wall * (p[:, 2] - py)
    room = scene.room_index(p[:, :2] + 0.1 * n[:, :2])
    rm = scene.room_material_cols
    mat = (
        floor * rm[0].take(room)
        + ceil * rm[2].take(room)
        + wall * scene.segment_material_f.take(iw)
        + rect * scene.rect_material_f.take(ir)
    )
    return Surface(p, n, torch.stack([u, v], -1), mat.long(), room)


def _room_lights(scene: Scene, room: torch.Tensor) -> torch.Tensor:
    """``(P, K)`` the light indices of each point's room (padded with a weight-0 dummy)."""
    return scene.room_lights.index_select(0, room)


def panel_lit(scene: Scene, p: torch.Tensor, room: torch.Tensor) -> torch.Tensor:
    """``(P,)`` 1.0 where ceiling points ``p (P, 3)`` are inside one of their room's light panels."""
    lid = _room_lights(scene, room)
    cols = scene.light_cols
    mx = cols[2].take(lid) - (cols[0].take(lid) - p[:, 0:1]).abs()
    my = cols[3].take(lid) - (cols[1].take(lid) - p[:, 1:2]).abs()
    inside = torch.sign(torch.minimum(mx, my).clamp_(min=0.0)) * cols[4].take(lid)
    return inside.amax(1)


def irradiance(scene: Scene, surf: Surface, kind: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Irradiance from the room's ambient and ceiling lights, and the panels' emission, ``(P, 3)`` each.

    Panels are small downward-facing emitters: ``E = sum_k cos_surface cos_panel / (d^2 + soft)``.
    A room's panels share one colour, so the sum over panels is a scalar per point.
    """
    lid = _room_lights(scene, surf.room)
    cols = scene.light_cols
    p, n = surf.p, surf.n
    wx, wy = cols[0].take(lid) - p[:, 0:1], cols[1].take(lid) - p[:, 1:2]
    wz = (scene.ceiling - p[:, 2:3]).clamp_min(0.0)
    d2 = wx * wx + wy * wy + wz * wz
    cos_s = (wx * n[:, 0:1] + wy * n[:, 1:2] + wz * n[:, 2:3]).clamp_min_(0.0)
    e = (cos_s * wz * cols[4].take(lid) / (d2.clamp_min(1e-8) * (d2 + _FALLOFF_SOFT))).sum(1)
    rgb = scene.light_rgb.index_select(0, surf.room)
    ambient = scene.ambient.take(surf.room) * (0.85 + 0.15 * n[:, 2])
    irr = torch.addcmul(ambient.unsqueeze(-1), e.unsqueeze(-1), rgb)
    emission = torch.zeros_like(irr)
    ceil = (kind == KIND_CEILING).nonzero().squeeze(1)
    if ceil.numel():
        lit = panel_lit(scene, p.index_select(0, ceil), surf.room.index_select(0, ceil))
        emission.index_copy_(0, ceil, lit.unsqueeze(-1) * PANEL_RADIANCE * rgb.index_select(0, ceil))
    return irr, emission


def diffuse_radiance(
    scene: Scene,
    tile: NoiseTile,
    origin: torch.Tensor,
    dirs: torch.Tensor,
    hit: Hit,
    angle: torch.Tensor | float,
) -> torch.Tensor:
    """View-independent radiance ``(P, 3)`` of hits (0 for misses).

    ``angle``: ``(P,)`` or scalar angular size of each ray's footprint (radians), for texture filtering.
    """
    surf = surface(scene, origin, dirs, hit)
    cos_i = (surf.n * dirs).sum(-1).abs().clamp_min(0.1)
    footprint = hit.t.nan_to_num(0.0, posinf=0.0) * angle / cos_i
    albedo = shade_albedo(scene.materials, surf.mat, surf.uv, footprint, tile)
    e, emission = irradiance(scene, surf, hit.kind)
    rgb = torch.addcmul(emission, albedo, e)
    return torch.where((hit.kind == KIND_NONE).unsqueeze(-1), 0.0, rgb)


def select(hit: Hit, idx: torch.Tensor) -> Hit:
    """The hits of rays ``idx``."""
    return Hit(*(getattr(hit, f).index_select(0, idx) for f in ("t", "kind", "index", "s")))


def shade(
    scene: Scene,
    tile: NoiseTile,
    origin: torch.Tensor,
    mirror: Sectors | None,
    dirs: torch.Tensor,
    hit: Hit,
    sector: torch.Tensor,
    angle: torch.Tensor | float,
    reflection: float,
) -> torch.Tensor:
    """Radiance ``(P, 3)`` of traced rays ``dirs (P, 3)`` from ``origin``, the floor mirror included.

    Args:
        mirror: sectors of the origin mirrored through the floor (None or ``reflection = 0``: off).
        sector: ``(P,)`` the rays' azimuth sectors (the mirrored rays share them).
        angle: footprint angle per ray (``(P,)`` or scalar).
    """
    rgb = diffuse_radiance(scene, tile, origin, dirs, hit, angle)
    if mirror is None or reflection <= 0:
        return rgb
    on_floor = (hit.kind == KIND_FLOOR).nonzero().squeeze(1)
    if on_floor.numel() == 0:
        return rgb
    d_m = dirs.index_select(0, on_floor) * torch.tensor([1.0, 1.0, -1.0])
    t0 = hit.t.index_select(0, on_floor)
    h_m = trace(scene, mirror, d_m, t_min=t0, floor=False, sector=sector.index_select(0, on_floor))
    a_m = angle.index_select(0, on_floor) if isinstance(angle, torch.Tensor) else angle
    refl = diffuse_radiance(scene, tile, mirror.origin, d_m, h_m, a_m)
    blended = torch.lerp(rgb.index_select(0, on_floor), refl, reflection)
    return rgb.index_copy(0, on_floor, blended)


def cast(
    scene: Scene,
    tile: NoiseTile,
    sectors: Sectors,
    mirror: Sectors | None,
    dirs: torch.Tensor,
    sector: torch.Tensor,
    angle: float,
    reflection: float,
    n_shade: int,
) -> tuple[torch.Tensor, Hit]:
    """Trace rays from ``sectors.origin`` and shade the first ``n_shade`` of them.

    Returns:
        radiance ``(n_shade, 3)`` and the hits of all ``P`` rays.
    """
    hit = trace(scene, sectors, dirs, sector=sector)
    first = Hit(hit.t[:n_shade], hit.kind[:n_shade], hit.index[:n_shade], hit.s[:n_shade])
    rgb = shade(
        scene, tile, sectors.origin, mirror, dirs[:n_shade], first, sector[:n_shade], angle, reflection
    )
    return rgb, hit


def _hit_key(scene: Scene, origin: torch.Tensor, dirs: torch.Tensor, hit: Hit) -> torch.Tensor:
    """``(P,)`` int64 identity of what a ray sees: the face, and on the ceiling whether a panel is lit.

    A ceiling point in a cell that a panel edge crosses gets a key of its own (negative, unique), so
    its pixel is never taken as uniform: panel edges are always super-sampled.
    """
    key = (hit.index + 2) * 16 + hit.kind * 2
    t = hit.t.nan_to_num(0.0, posinf=0.0).unsqueeze(-1)
    code = scene.panel_map.view(-1).take(scene.cell_index(origin[:2] + t * dirs[:, :2]))
    code = code * (hit.kind == KIND_CEILING).long()
    lit, edge = code % 2, code // 2
    unique = -10 - torch.arange(key.numel())
    return key + lit + edge * (unique - key - lit)


@dataclass
class Frame:
    """One rendered spherical frame (front | back).

    Attributes:
        image: ``(S, 2 S, 3)`` float32 in [0, 1] (after the tone curve, before sensor effects).
        depth: ``(S, 2 S)`` float32 Z-depth in metres along each lens's optical axis (0 = none:
            outside the image circle or beyond 90 degrees).
        floor: ``(S, 2 S)`` bool, the pixel-centre ray hits the floor.
        radiance: ``(S, 2 S, 3)`` float32 linear radiance (box-filtered sub-samples).
    """

    image: torch.Tensor
    depth: torch.Tensor
    floor: torch.Tensor
    radiance: torch.Tensor


def tone(radiance: torch.Tensor, exposure: float) -> torch.Tensor:
    """The renderer's tone curve, radiance -> [0, 1)."""
    return 1.0 - torch.exp(-exposure * radiance)


class FisheyeRenderer:
    """Renders the rig's two lenses at planar robot poses in a scene.

    Geometry is sampled at ``ss x ss`` sub-samples and the pixel centre. A pixel whose sub-samples
    all see what its centre sees (the same face; for the ceiling the same light-panel state) is
    shaded once, at its centre, with the texture filtered to the whole pixel's footprint -- what the
    box filter of ``ss x ss`` shaded sub-samples computes, at a fraction of the cost. Other pixels
    (silhouettes, panel edges, the robot body's outline, the image circle) average their shaded
    sub-samples.

    Args:
        rays: the rig's precomputed rays (:func:`depth360.sim.robot.rig_rays`).
        shading: :class:`Shading`.
    """

    def __init__(self, rays: RigRays, shading: Shading | None = None) -> None:
        self.rays = rays
        self.shading = shading or Shading()
        s, ss = rays.size, rays.ss
        lenses = [rays.front, rays.back]
        # Lenses sharing a centre (the default rig) are traced together.
        groups: list[list[int]] = []
        for i, lr in enumerate(lenses):
            for g in groups:
                if torch.allclose(lenses[g[0]].origin, lr.origin, atol=1e-6):
                    g.append(i)
                    break
            else:
                groups.append([i])
        # Sub-sample (lens, row, col) -> pixel index in the (2 S S) pixel list.
        sub_rows = torch.arange(s * ss) // ss
        pix = (sub_rows.view(-1, 1) * s + sub_rows.view(1, -1)).reshape(-1)
        self._groups = []
        for g in groups:
            sub_sel, sub_dirs, c_sel, c_dirs = [], [], [], []
            for i in g:
                lr = lenses[i]
                sv = (lr.sub_valid & torch.isinf(lr.sub_body)).reshape(-1)
                sub_sel.append(sv.nonzero().squeeze(1) + i * (s * ss) ** 2)
                sub_dirs.append(lr.sub_dirs.reshape(-1, 3)[sv])
                cv = (lr.valid & torch.isinf(lr.body)).reshape(-1)
                c_sel.append(cv.nonzero().squeeze(1) + i * s * s)
                c_dirs.append(lr.dirs.reshape(-1, 3)[cv])
            dirs = torch.cat(sub_dirs + c_dirs)
            sub_sel_t = torch.cat(sub_sel)
            lens_of_sub = sub_sel_t // (s * ss) ** 2
            self._groups.append(
                {
                    "origin": lenses[g[0]].origin,
                    "dirs": dirs,
                    "azimuth": torch.atan2(dirs[:, 1], dirs[:, 0]),
                    "sub_sel": sub_sel_t,
                    "sub_pixel": pix[sub_sel_t % (s * ss) ** 2] + lens_of_sub * s * s,
                    "c_sel": torch.cat(c_sel),
                    "n_sub": int(sub_sel_t.numel()),
                }
            )
        # Static body colour (the body is rigid; a mild top-lit gradient keeps it from being flat).
        body_sub = []
        for lr in lenses:
            lit = 0.7 + 0.3 * (-lr.sub_dirs[..., 2]).clamp(0, 1)
            body_sub.append(
                torch.where(torch.isinf(lr.sub_body), 0.0, self.shading.body_albedo * lit).reshape(-1)
            )
        self._body_sub = torch.cat(body_sub).unsqueeze(-1).expand(-1, 3).contiguous()
        depth = []
        for lr in lenses:
            z = torch.where(torch.isinf(lr.body), 0.0, lr.body * lr.cos_axis)
            depth.append(torch.where(lr.valid & (lr.cos_axis > 0), z, 0.0).reshape(-1))
        self._body_depth = torch.cat(depth)
        self._cos_axis = torch.cat([lr.cos_axis.reshape(-1) for lr in lenses])

    def render(self, scene: Scene, pose: tuple[float, float, float], tile: NoiseTile) -> Frame:
        """Render at robot pose ``(x, y, yaw)`` (world frame, metres / radians).

        Args:
            tile: the domain's noise tile (:func:`depth360.sim.materials.noise_tile`).
        """
        s, ss = self.rays.size, self.rays.ss
        n_pix = 2 * s * s
        sh = self.shading
        x, y, yaw = (float(v) for v in pose)
        c, sn = math.cos(yaw), math.sin(yaw)
        Rz = torch.tensor([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        depth = self._body_depth.clone()
        floor = torch.zeros(n_pix, dtype=torch.bool)
        sub_key = torch.full((2 * (s * ss) ** 2,), -1, dtype=torch.long)
        c_key = torch.full((n_pix,), -2, dtype=torch.long)
        traced = []
        for g in self._groups:
            origin = torch.tensor([x, y, 0.0]) + Rz @ g["origin"]
            sectors, mirror = build_sector_pair(scene, origin, sh.sectors, mirror=sh.reflection > 0)
            dirs = g["dirs"] @ Rz.T
            sector = azimuth_sector(g["azimuth"] + yaw, sh.sectors)
            hit = trace(scene, sectors, dirs, sector=sector)
            key = _hit_key(scene, origin, dirs, hit)
            n = g["n_sub"]
            sub_key.index_copy_(0, g["sub_sel"], key[:n])
            c_key.index_copy_(0, g["c_sel"], key[n:])
            t_c, cos_c = hit.t[n:], self._cos_axis.index_select(0, g["c_sel"])
            depth.index_copy_(0, g["c_sel"], torch.where(torch.isfinite(t_c) & (cos_c > 0), t_c * cos_c, 0.0))
            floor.index_copy_(0, g["c_sel"], hit.kind[n:] == KIND_FLOOR)
            traced.append((origin, mirror, dirs, sector, hit))
        per_pixel = sub_key.view(2, s, ss, s, ss).permute(0, 1, 3, 2, 4).reshape(n_pix, ss * ss)
        uniform = (per_pixel == c_key.unsqueeze(1)).all(1)
        sub_rgb = self._body_sub.clone()
        c_rgb = torch.zeros(n_pix, 3)
        for g, (origin, mirror, dirs, sector, hit) in zip(self._groups, traced):
            n = g["n_sub"]
            c_idx = uniform.index_select(0, g["c_sel"]).nonzero().squeeze(1)
            s_idx = (~uniform.index_select(0, g["sub_pixel"])).nonzero().squeeze(1)
            sel = torch.cat([c_idx + n, s_idx])
            angle = torch.cat(
                [
                    torch.full((c_idx.numel(),), ss * self.rays.sub_angle),
                    torch.full((s_idx.numel(),), self.rays.sub_angle),
                ]
            )
            d_sel, h_sel, s_sel = dirs.index_select(0, sel), select(hit, sel), sector.index_select(0, sel)
            rgb = shade(scene, tile, origin, mirror, d_sel, h_sel, s_sel, angle, sh.reflection)
            c_rgb.index_copy_(0, g["c_sel"].index_select(0, c_idx), rgb[: c_idx.numel()])
            sub_rgb.index_copy_(0, g["sub_sel"].index_select(0, s_idx), rgb[c_idx.numel() :])
        box = sub_rgb.view(2, s, ss, s, ss, 3).mean(dim=(2, 4)).reshape(n_pix, 3)
        radiance = torch.where(uniform.unsqueeze(-1), c_rgb, box).view(2, s, s, 3)
        radiance = torch.cat([radiance[0], radiance[1]], dim=1)
        depth = torch.cat([depth[: s * s].view(s, s), depth[s * s :].view(s, s)], dim=1)
        floor = torch.cat([floor[: s * s].view(s, s), floor[s * s :].view(s, s)], dim=1)
        return Frame(tone(radiance, sh.exposure), depth, floor, radiance)
