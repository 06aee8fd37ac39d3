"""Vectorised ray casting of a 2.5D scene from one origin.

All rays of a camera, a lidar or the floor reflection share a point in the floor plan (the camera
centre; a reflected ray is the ray from the camera mirrored through the floor), so the scene is
culled once per origin into azimuth sectors:

1. faces turned away from the origin are dropped (prisms are closed solids);
2. each remaining face covers an interval of azimuths; a full-height wall that covers a whole
   sector *occludes* it beyond its farthest point there;
3. a sector's candidates are the faces that overlap it and start before its occluder.

A ray then tests only its sector's few candidates (a padded ``(P, K)`` gather) plus the floor and the
ceiling. The result is exact (culling only removes faces that cannot be the first hit) for hits
above the floor: camera rays, and mirrored rays from where they cross the floor (``t_min``); a ray
that starts below the floor could pass under an occluding wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from depth360.sim.scene import Scene

KIND_NONE, KIND_FLOOR, KIND_CEILING, KIND_WALL, KIND_RECT = 0, 1, 2, 3, 4

#: Tolerance (m / fraction) that closes cracks at face junctions.
_EPS = 1e-5


@dataclass
class Sectors:
    """Per-origin culling of a scene.

    Attributes:
        origin: ``(3,)`` the rays' origin (world frame).
        n: number of azimuth sectors.
        seg_idx: ``(n, Ks)`` candidate vertical faces per sector (``S`` = a dummy that never hits).
        rect_idx: ``(n, Kr)`` candidate horizontal faces per sector (``R`` = dummy).
        seg: ``(S + 1, 8)`` per-origin face rows ``ax', ay', ex, ey, numt, 0, z0, z1``
            (``a' = a - origin``, ``numt = a' x e``).
        rect: ``(R + 1, 7)`` ``cx', cy', cos, sin, hx, hy, z``.
        seg_count, rect_count: ``(n,)`` number of real candidates per sector (rows are left-packed).
    """

    origin: torch.Tensor
    n: int
    seg_idx: torch.Tensor
    rect_idx: torch.Tensor
    seg: torch.Tensor
    rect: torch.Tensor
    seg_count: torch.Tensor
    rect_count: torch.Tensor

    def __post_init__(self) -> None:
        # Column-major copies for the kernels: one contiguous vector per candidate slot / field.
        self.seg_idx_t = self.seg_idx.T.contiguous()
        self.rect_idx_t = self.rect_idx.T.contiguous()
        self.seg_cols = self.seg.T.contiguous()
        self.rect_cols = self.rect.T.contiguous()


@dataclass
class Hit:
    """First hits of ``P`` rays.

    Attributes:
        t: ``(P,)`` distance along the unit ray (inf where nothing was hit).
        kind: ``(P,)`` int64 :data:`KIND_FLOOR` ... :data:`KIND_RECT` (:data:`KIND_NONE` for a miss).
        index: ``(P,)`` int64 face index into ``scene.segments`` / ``scene.rects`` (-1 otherwise).
        s: ``(P,)`` position along a vertical face in [0, 1] (0 otherwise).
    """

    t: torch.Tensor
    kind: torch.Tensor
    index: torch.Tensor
    s: torch.Tensor


def _wrap(a: torch.Tensor) -> torch.Tensor:
    """Angles to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def _segment_distance(p: torch.Tensor, a: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
    """Distance from ``p (2,)`` to segments ``a + s e``, ``(S, 2)`` -> ``(S,)``."""
    s = (((p - a) * e).sum(-1) / (e * e).sum(-1).clamp_min(1e-12)).clamp(0.0, 1.0)
    return torch.linalg.vector_norm(a + s.unsqueeze(-1) * e - p, dim=-1)


def _padded(mask: torch.Tensor, dummy: int) -> torch.Tensor:
    """``(n, S)`` bool -> ``(n, K)`` indices of each row's True entries (ascending), padded with ``dummy``."""
    k = max(int(mask.sum(1).max()) if mask.numel() else 0, 1)
    rows, cols = mask.nonzero(as_tuple=True)
    slot = torch.cumsum(mask, 1).sub_(1)[rows, cols]
    out = torch.full((mask.shape[0], k), dummy, dtype=torch.long)
    out[rows, slot] = cols
    return out


def build_sectors(scene: Scene, origin: torch.Tensor, n: int = 720) -> Sectors:
    """Cull ``scene`` for rays from ``origin (3,)`` into ``n`` azimuth sectors."""
    return build_sector_pair(scene, origin, n, mirror=False)[0]


def build_sector_pair(
    scene: Scene, origin: torch.Tensor, n: int = 720, mirror: bool = True
) -> tuple[Sectors, Sectors | None]:
    """Sectors of ``origin (3,)`` and of its mirror image through the floor (None if not ``mirror``).

    The floor-plan part of the culling is shared: only which horizontal faces are visible differs.
    """
    o = origin.to(torch.float32)
    o_xy = o[:2]
    width = 2 * math.pi / n
    centres = (torch.arange(n, dtype=torch.float32) + 0.5) * width - math.pi  # (n,)

    seg = scene.segments
    a, e, nrm = seg[:, 0:2] - o_xy, seg[:, 2:4], seg[:, 4:6]
    front = (a * nrm).sum(-1) < 0.0  # origin on the outward side
    seg_f = front.nonzero().squeeze(1)
    af, ef = a.index_select(0, seg_f), e.index_select(0, seg_f)
    ang_a = torch.atan2(af[:, 1], af[:, 0])
    b = af + ef
    diff = _wrap(torch.atan2(b[:, 1], b[:, 0]) - ang_a)
    start = torch.where(diff > 0, ang_a, ang_a + diff)
    span = diff.abs()
    rel = (
        torch.remainder(centres.unsqueeze(0) - start.unsqueeze(1) + width / 2, 2 * math.pi) - width / 2
    )  # (Sf, n)
    overlap = rel <= span.unsqueeze(1) + width / 2 + 1e-4
    # Occluders: full-height walls covering a whole sector; distance to the wall line along the two
    # sector edges (the larger one bounds everything behind it in the sector).
    full = ((seg[:, 6] <= 0.0) & (seg[:, 7] >= scene.ceiling)).index_select(0, seg_f)
    covers = full.unsqueeze(1) & (rel >= width / 2) & (rel <= span.unsqueeze(1) - width / 2)
    numt = a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]
    numt_f = numt.index_select(0, seg_f)
    edges = torch.cat([centres - width / 2, centres[-1:] + width / 2])  # (n + 1,) shared sector edges
    den = torch.cos(edges).unsqueeze(0) * ef[:, 1:2] - torch.sin(edges).unsqueeze(0) * ef[:, 0:1]
    dist = numt_f.unsqueeze(1) / torch.where(den.abs() > 1e-12, den, -1e-12)
    far = torch.maximum(dist[:, :-1], dist[:, 1:])
    far = torch.where(covers & (far > 0), far, math.inf)
    occ = far.amin(0) if far.shape[0] else torch.full((n,), math.inf)
    near = _segment_distance(o_xy, af + o_xy, ef)
    seg_cand = overlap & (near.unsqueeze(1) <= occ.unsqueeze(0) + 1e-4)
    full_mask = torch.zeros(seg.shape[0], n, dtype=torch.bool)
    full_mask.index_copy_(0, seg_f, seg_cand)

    rect = scene.rects
    c_xy = rect[:, 0:2] - o_xy
    cs, sn, hx, hy = rect[:, 2], rect[:, 3], rect[:, 4], rect[:, 5]
    local_x = -(cs * c_xy[:, 0] + sn * c_xy[:, 1])
    local_y = sn * c_xy[:, 0] - cs * c_xy[:, 1]
    inside = (local_x.abs() <= hx + 1e-3) & (local_y.abs() <= hy + 1e-3)
    corners = []
    for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        corners.append(c_xy + torch.stack([cs * sx * hx - sn * sy * hy, sn * sx * hx + cs * sy * hy], -1))
    corners_t = torch.stack(corners, 1)  # (R, 4, 2)
    ang_c = torch.atan2(c_xy[:, 1], c_xy[:, 0])
    rel_corner = _wrap(torch.atan2(corners_t[..., 1], corners_t[..., 0]) - ang_c.unsqueeze(1))
    lo = ang_c + rel_corner.amin(1)
    r_span = rel_corner.amax(1) - rel_corner.amin(1)
    r_rel = torch.remainder(centres.unsqueeze(0) - lo.unsqueeze(1) + width / 2, 2 * math.pi) - width / 2
    r_overlap = (r_rel <= r_span.unsqueeze(1) + width / 2 + 1e-4) | inside.unsqueeze(1)
    d_x = (local_x.abs() - hx).clamp_min(0.0)
    d_y = (local_y.abs() - hy).clamp_min(0.0)
    r_near = torch.sqrt(d_x * d_x + d_y * d_y)
    rect_2d = r_overlap & (r_near.unsqueeze(1) <= occ.unsqueeze(0) + 1e-4)

    n_seg, n_rect = seg.shape[0], rect.shape[0]
    seg_idx = _padded(full_mask.T, n_seg)
    seg_count = full_mask.sum(0)
    # The dummy row's empty height range never hits.
    seg_rows = torch.cat(
        [torch.stack([a[:, 0], a[:, 1], e[:, 0], e[:, 1], numt, numt * 0, seg[:, 6], seg[:, 7]], -1),
         torch.tensor([[0, 0, 0, 0, 0, 0, 1.0, -1.0]])]
    ).contiguous()  # fmt: skip
    rect_rows = torch.cat(
        [
            torch.stack([c_xy[:, 0], c_xy[:, 1], cs, sn, hx, hy, rect[:, 6]], -1),
            torch.tensor([[0, 0, 1, 0, -1, -1, 1e9]]),
        ]
    ).contiguous()

    def with_origin(z: float) -> Sectors:
        # Tops are seen from above, bottoms from below.
        visible = torch.where(rect[:, 7] > 0, rect[:, 6] < z, rect[:, 6] > z)
        rect_mask = (visible.unsqueeze(1) & rect_2d).T
        return Sectors(
            origin=torch.stack([o_xy[0], o_xy[1], torch.tensor(z)]),
            n=n,
            seg_idx=seg_idx,
            rect_idx=_padded(rect_mask, n_rect),
            seg=seg_rows,
            rect=rect_rows,
            seg_count=seg_count,
            rect_count=rect_mask.sum(1),
        )

    oz = float(o[2])
    return with_origin(oz), (with_origin(-oz) if mirror else None)


def sector_of(dirs: torch.Tensor, n: int) -> torch.Tensor:
    """``(P, 3)`` directions -> ``(P,)`` azimuth sector index."""
    return azimuth_sector(torch.atan2(dirs[:, 1], dirs[:, 0]), n)


def azimuth_sector(azimuth: torch.Tensor, n: int) -> torch.Tensor:
    """``(P,)`` azimuths (radians, any range) -> ``(P,)`` sector index."""
    return torch.remainder(torch.floor((azimuth + math.pi) * (n / (2 * math.pi))).long(), n)


def trace(
    scene: Scene,
    sectors: Sectors,
    dirs: torch.Tensor,
    *,
    t_min: torch.Tensor | None = None,
    floor: bool = True,
    sector: torch.Tensor | None = None,
) -> Hit:
    """First hit of unit rays from ``sectors.origin``.

    Args:
        scene: the scene ``sectors`` was built for.
        sectors: :func:`build_sectors` for the rays' origin.
        dirs: ``(P, 3)`` unit directions (world frame).
        t_min: ``(P,)`` hits closer than this are ignored (reflected rays start on the floor).
        floor: whether the floor plane can be hit (off for rays reflected by it).
        sector: ``(P,)`` precomputed :func:`azimuth_sector` of ``dirs`` (saves an atan2 per ray).

    Returns:
        :class:`Hit`.

    The kernels are written with arithmetic only (masks as 0/1 floats from ``sign``, running minima
    with ``torch.minimum``): on CPU, torch's ``where``, ``masked_fill`` and ``min(dim)`` cost tens of
    times more than a multiply. Every ray tests its sector's first candidate; the few rays whose
    sector has more (near corners) test the rest as a subset.
    """
    if sector is None:
        sector = sector_of(dirs, sectors.n)
    sec = sectors
    oz = float(sec.origin[2])
    d = dirs.T.contiguous()
    dx, dy, dz = d[0], d[1], d[2]
    lo = torch.full_like(dx, _EPS) if t_min is None else t_min + _EPS
    # Floor and ceiling planes (floor: dz < 0, ceiling: dz > 0).
    up = _step(dz)
    t_plane = (up * scene.ceiling - oz) / dz
    t_plane = torch.nan_to_num(t_plane, nan=_BIG, posinf=_BIG, neginf=_BIG)
    if not floor:
        t_plane = t_plane + (1.0 - up) * _BIG
    t_plane = _keep(t_plane, _step(t_plane - lo))

    # Vertical faces: the first candidate for every ray, the others for the rays that have them.
    best = _seg_slot(sec, 0, sector, dx, dy, dz, lo, oz)
    more = sec.seg_count.take(sector) > 1
    if bool(more.any()):
        sub = more.nonzero().squeeze(1)
        args = (sector.take(sub), dx.take(sub), dy.take(sub), dz.take(sub), lo.take(sub), oz)
        part = tuple(x.take(sub) for x in best)
        for k in range(1, sec.seg_idx.shape[1]):
            part = _merge(part, _seg_slot(sec, k, *args))
        best = tuple(x.index_copy(0, sub, y) for x, y in zip(best, part))
    t_seg, i_seg, s_seg = best

    # Horizontal faces, for the rays whose sector has any.
    t_rect = torch.full_like(dx, _BIG)
    i_rect = torch.full_like(dx, -1.0)
    has = sec.rect_count.take(sector) > 0
    if bool(has.any()):
        sub = has.nonzero().squeeze(1)
        args = (sector.take(sub), dx.take(sub), dy.take(sub), dz.take(sub), lo.take(sub), oz)
        part = _rect_slot(sec, 0, *args)
        for k in range(1, sec.rect_idx.shape[1]):
            part = _merge(part, _rect_slot(sec, k, *args))
        t_rect = t_rect.index_copy(0, sub, part[0])
        i_rect = i_rect.index_copy(0, sub, part[1])

    is_seg = _step(t_rect - t_seg) * _step(t_plane - t_seg)
    is_rect = (1.0 - is_seg) * _step(t_plane - t_rect)
    is_plane = 1.0 - is_seg - is_rect
    t_best = torch.minimum(t_plane, torch.minimum(t_seg, t_rect))
    miss = _step(t_best - 0.5 * _BIG)
    kind = (is_seg * KIND_WALL + is_rect * KIND_RECT + is_plane * (KIND_FLOOR + up)) * (1.0 - miss)
    index = is_seg * i_seg + is_rect * i_rect - is_plane
    return Hit(t_best / (1.0 - miss), kind.long(), index.long(), s_seg * is_seg)


#: Stands for "no hit" inside the kernels (finite, so that 0/1 masks can multiply it).
_BIG = 1e30


def _step(x: torch.Tensor) -> torch.Tensor:
    """1.0 where ``x > 0``, else 0.0 (as float arithmetic)."""
    return torch.sign(x).clamp_(min=0.0)


def _keep(t: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """``t`` where ``valid`` is 1, :data:`_BIG` where it is 0 (``t`` finite)."""
    return t * valid + (1.0 - valid) * _BIG


def _merge(a: tuple[torch.Tensor, ...], b: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
    """Running minimum of ``(t, payload...)`` tuples (the earlier candidate wins ties)."""
    better = _step(a[0] - b[0])
    return (torch.minimum(a[0], b[0]),) + tuple(x + better * (y - x) for x, y in zip(a[1:], b[1:]))


def _seg_slot(
    sec: Sectors, k: int, sector: torch.Tensor, dx, dy, dz, lo, oz: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate ``k`` of each ray's sector among the vertical faces: ``(t, face index, s)``.

    ``o + t d = a + s e`` in the plan; a front face has ``d x e < 0``.
    """
    ids = sec.seg_idx_t[k].take(sector)
    ax, ay, ex, ey, numt, _, z0, z1 = (c.take(ids) for c in sec.seg_cols)
    den = dx * ey - dy * ex
    den_safe = torch.minimum(den, torch.tensor(-1e-30))
    t = numt / den_safe
    s = (ax * dy - ay * dx) / den_safe
    z = t * dz + oz
    m = torch.minimum(torch.minimum(-den, t - lo), torch.minimum(s + _EPS, (1.0 + _EPS) - s))
    m = torch.minimum(m, torch.minimum(z - z0, z1 - z))
    valid = _step(m)
    return _keep(t, valid), ids.float(), s.clamp(0.0, 1.0)


def _rect_slot(
    sec: Sectors, k: int, sector: torch.Tensor, dx, dy, dz, lo, oz: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Candidate ``k`` among the horizontal faces: plane ``z = zc``, inside the rectangle."""
    ids = sec.rect_idx_t[k].take(sector)
    cx, cy, cs, sn, hx, hy, zc = (c.take(ids) for c in sec.rect_cols)
    t = (zc - oz) / (dz + 1e-30)
    px, py = t * dx - cx, t * dy - cy
    qx, qy = cs * px + sn * py, cs * py - sn * px
    m = torch.minimum(t - lo, torch.minimum(hx - qx.abs(), hy - qy.abs())).nan_to_num_(nan=-1.0)
    return _keep(torch.nan_to_num(t, nan=_BIG, posinf=_BIG, neginf=_BIG), _step(m)), ids.float()
