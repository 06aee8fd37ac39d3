"""Procedural 2.5D indoor floors: rooms, a corridor, doorways, furniture, pillars and ceiling lights.

A scene is a flat floor (``z = 0``), a flat ceiling (``z = ceiling``) and a list of oriented
rectangular *prisms* (walls, lintels over doorways, furniture, table tops and legs, pillars), each a
rectangle in the floor plane extruded over ``[z0, z1]``. Everything the renderer needs is derived
from the prisms: vertical faces (:attr:`Scene.segments`) and horizontal faces (:attr:`Scene.rects`).
Prisms are closed solids, so only faces turned towards a ray's origin can be hit first (the tracer
culls the others).

Layout (all sizes are config ranges): a rectangular floor cut by one corridor along its long axis;
the bands either side are split into rooms, deep rooms sometimes into an outer and an inner room.
Every room has a doorway to the corridor (sometimes a wide opening), neighbours sometimes share a
door. Rooms are the lighting cells: every room has its own ceiling lights, floor, wall and ceiling
materials. Everything is drawn from ``numpy.random.default_rng(seed)``, so a seed gives the same
scene bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from depth360.sim.materials import Palette, make_materials

#: Raster resolution (m) of the room-id map used for lighting and floor/ceiling materials.
ROOM_CELL = 0.05

WALL_THICKNESS = 0.12
DOOR_HEIGHT = 2.1

# Prism kinds (column 7 of Scene.prisms).
PRISM_WALL, PRISM_LINTEL, PRISM_FURNITURE, PRISM_PILLAR = 0, 1, 2, 3


#: The SceneConfig fields that are (min, max) ranges, sampled per scene.
RANGE_FIELDS = ("length", "width", "corridor_width", "room_width", "ceiling", "door_width", "light_spacing")


@dataclass
class SceneConfig:
    """Ranges of the procedural layout (metres).

    ``length``/``width`` the floor size, ``corridor_width``, ``room_width`` (along the corridor),
    ``ceiling`` height, ``door_width``; ``furniture_density`` boxes per square metre; ``light_spacing``
    between ceiling panels; probabilities of a wide opening, of a door between neighbouring rooms, of
    pillars in a large room.
    """

    length: tuple[float, float] = (16.0, 24.0)
    width: tuple[float, float] = (11.0, 16.0)
    corridor_width: tuple[float, float] = (1.8, 2.6)
    room_width: tuple[float, float] = (3.2, 6.5)
    ceiling: tuple[float, float] = (2.5, 3.1)
    door_width: tuple[float, float] = (1.0, 1.5)
    furniture_density: float = 0.12
    light_spacing: tuple[float, float] = (2.2, 3.2)
    p_wide_opening: float = 0.2
    p_neighbour_door: float = 0.35
    p_pillars: float = 0.5
    p_inner_room: float = 0.5

    def validate(self, prefix: str = "scene") -> None:
        for name in RANGE_FIELDS:
            lo_hi = getattr(self, name)
            if len(lo_hi) != 2 or not (0 < lo_hi[0] <= lo_hi[1]) or not all(map(math.isfinite, lo_hi)):
                raise ValueError(
                    f"{prefix}.{name}: expected a range [low, high] with 0 < low <= high, got {lo_hi}"
                )
        if self.room_width[0] < 2.0:
            raise ValueError(f"{prefix}.room_width: expected rooms at least 2 m wide, got {self.room_width}")
        if self.door_width[1] > self.room_width[0] - 0.6:
            raise ValueError(
                f"{prefix}.door_width: expected doors narrower than the narrowest room minus 0.6 m "
                f"({self.room_width[0] - 0.6:.2f} m), got {self.door_width}"
            )
        if self.ceiling[0] <= DOOR_HEIGHT + 0.1:
            raise ValueError(
                f"{prefix}.ceiling: expected ceilings above the {DOOR_HEIGHT} m doors, got {self.ceiling}"
            )
        if self.width[0] < self.corridor_width[1] + 2 * 2.5:
            raise ValueError(
                f"{prefix}.width: expected at least corridor + 2 x 2.5 m of rooms "
                f"({self.corridor_width[1] + 5:.1f} m), got {self.width}"
            )
        if self.length[0] < self.room_width[1]:
            raise ValueError(
                f"{prefix}.length: expected at least one room width ({self.room_width[1]}), got {self.length}"
            )
        if self.furniture_density < 0 or self.furniture_density > 0.5:
            raise ValueError(
                f"{prefix}.furniture_density: expected 0 <= density <= 0.5 per m^2, "
                f"got {self.furniture_density}"
            )
        for name in ("p_wide_opening", "p_neighbour_door", "p_pillars", "p_inner_room"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{prefix}.{name}: expected a probability in [0, 1], got {p}")


@dataclass
class Room:
    """An axis-aligned room ``[x0, x1] x [y0, y1]`` and its material indices."""

    x0: float
    y0: float
    x1: float
    y1: float
    kind: str  # "room" or "corridor"
    floor_mat: int = 0
    wall_mat: int = 0
    ceiling_mat: int = 0

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)


@dataclass
class Scene:
    """A generated floor, as tensors the tracer and the shader read.

    Attributes:
        seed: the scene's seed.
        ceiling: ceiling height (m).
        bounds: ``(x0, y0, x1, y1)`` of the floor (outer wall centre lines).
        prisms: ``(N, 8)`` float64 ``cx, cy, hx, hy, yaw, z0, z1, kind`` (``PRISM_*``).
        segments: ``(S, 10)`` float32 vertical faces ``ax, ay, ex, ey, nx, ny, z0, z1, length, u0``
            (start point, edge vector, outward unit normal, height range, length, texture offset).
        segment_material: ``(S,)`` int64.
        rects: ``(R, 9)`` float32 horizontal faces ``cx, cy, cos, sin, hx, hy, z, facing, 0`` (facing
            +1 for a top seen from above, -1 for a bottom seen from below).
        rect_material: ``(R,)`` int64.
        lights: ``(L + 1, 5)`` float32 ceiling panels ``cx, cy, hx, hy, weight`` (the last one is a
            dummy of weight 0).
        light_rgb: ``(n_rooms + 1, 3)`` float32 colour x intensity of each room's panels.
        room_lights: ``(n_rooms + 1, K)`` int64 light indices per room, padded with ``L`` (the
            dummy); the last row is for points outside every room.
        room_map: ``(H, W)`` int64 room index per ``ROOM_CELL`` cell (``n_rooms`` = none).
        panel_map: ``(H, W)`` int64 per cell of the same grid: 0 no light panel above, 1 inside a
            panel, 2 a panel edge crosses the cell.
        room_materials: ``(n_rooms + 1, 3)`` int64 floor, wall, ceiling material per room.
        materials: ``(M, F)`` float32 material table (see :mod:`depth360.sim.materials`).
        rooms: the room rectangles.
        ambient: ``(n_rooms + 1,)`` float32 ambient irradiance per room.
    """

    seed: int
    ceiling: float
    bounds: tuple[float, float, float, float]
    prisms: np.ndarray
    segments: torch.Tensor
    segment_material: torch.Tensor
    rects: torch.Tensor
    rect_material: torch.Tensor
    lights: torch.Tensor
    light_rgb: torch.Tensor
    room_lights: torch.Tensor
    room_map: torch.Tensor
    panel_map: torch.Tensor
    room_materials: torch.Tensor
    materials: torch.Tensor
    rooms: list[Room]
    ambient: torch.Tensor

    def __post_init__(self) -> None:
        # Column-major copies for the renderer's gathers (``take`` of contiguous columns).
        self.segment_cols = self.segments.T.contiguous()
        self.rect_cols = self.rects.T.contiguous()
        self.light_cols = self.lights.T.contiguous()
        self.room_material_cols = self.room_materials.T.float().contiguous()
        self.segment_material_f = self.segment_material.float()
        self.rect_material_f = self.rect_material.float()

    def cell_index(self, xy: torch.Tensor) -> torch.Tensor:
        """``(..., 2)`` floor-plan points -> ``(...)`` flat index of their ``ROOM_CELL`` cell."""
        x0, y0 = self.bounds[0], self.bounds[1]
        h, w = self.room_map.shape
        col = ((xy[..., 0] - x0) / ROOM_CELL).clamp(0, w - 1).long()
        row = ((xy[..., 1] - y0) / ROOM_CELL).clamp(0, h - 1).long()
        return row * w + col

    def room_index(self, xy: torch.Tensor) -> torch.Tensor:
        """``(..., 2)`` floor-plan points -> ``(...)`` room index (``n_rooms`` outside every room)."""
        return self.room_map.view(-1).take(self.cell_index(xy))


# ---------------------------------------------------------------------------------------- layout


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(lo_hi[0], lo_hi[1]))


def _split_widths(rng: np.random.Generator, total: float, lo_hi: tuple[float, float]) -> list[float]:
    """Random widths in ``lo_hi`` that add up to ``total`` (the last one absorbs the rest)."""
    widths: list[float] = []
    left = total
    while left > lo_hi[1]:
        w = _uniform(rng, lo_hi)
        if left - w < lo_hi[0]:
            w = left / 2.0 if left / 2.0 >= lo_hi[0] else left
        widths.append(w)
        left -= w
    if left > 1e-9:
        if left < lo_hi[0] and widths:
            widths[-1] += left
        else:
            widths.append(left)
    return widths


@dataclass
class _WallLine:
    """An axis-aligned wall centre line with door openings ``(lo, hi, height)`` along it."""

    axis: str  # "x": runs along x at y = coord; "y": runs along y at x = coord
    coord: float
    lo: float
    hi: float
    openings: list[tuple[float, float, float]]


def _layout(
    rng: np.random.Generator, cfg: SceneConfig, ceiling: float
) -> tuple[list[Room], list[_WallLine], list]:
    """Rooms, wall lines (with doorways) and door centres of one floor."""
    length, width = _uniform(rng, cfg.length), _uniform(rng, cfg.width)
    cw = _uniform(rng, cfg.corridor_width)
    yc = float(rng.uniform(2.5, width - cw - 2.5))
    rooms = [Room(0.0, yc, length, yc + cw, "corridor")]
    walls = [
        _WallLine("x", 0.0, 0.0, length, []),
        _WallLine("x", width, 0.0, length, []),
        _WallLine("y", 0.0, 0.0, width, []),
        _WallLine("y", length, 0.0, width, []),
    ]
    corridor_walls = {
        "south": _WallLine("x", yc, 0.0, length, []),
        "north": _WallLine("x", yc + cw, 0.0, length, []),
    }
    walls += list(corridor_walls.values())
    doors: list[tuple[float, float]] = []

    def door_on(line: _WallLine, lo: float, hi: float, wide: bool) -> None:
        span = hi - lo
        if wide:
            dw = float(rng.uniform(min(2.0, span - 1.0), span - 0.8))
            height = ceiling + 1.0 if rng.random() < 0.5 else DOOR_HEIGHT + 0.2
        else:
            dw = _uniform(rng, cfg.door_width)
            height = DOOR_HEIGHT
        c = float(rng.uniform(lo + 0.3 + dw / 2, hi - 0.3 - dw / 2))
        line.openings.append((c - dw / 2, c + dw / 2, height))
        doors.append((c, line.coord) if line.axis == "x" else (line.coord, c))

    for band, (b0, b1) in (("south", (0.0, yc)), ("north", (yc + cw, width))):
        x = 0.0
        band_rooms: list[Room] = []
        for w in _split_widths(rng, length, cfg.room_width):
            room = Room(x, b0, x + w, b1, "room")
            if x > 0.0:
                walls.append(_WallLine("y", x, b0, b1, []))
            band_rooms.append(room)
            x += w
        for k, room in enumerate(band_rooms):
            wide = rng.random() < cfg.p_wide_opening
            door_on(corridor_walls[band], room.x0, room.x1, wide)
            depth = room.y1 - room.y0
            if depth > 6.5 and rng.random() < cfg.p_inner_room:
                # Split off an inner room (away from the corridor), reached through the outer one.
                cut = float(rng.uniform(2.8, depth - 2.8))
                y_cut = room.y0 + cut if band == "north" else room.y1 - cut
                inner = (
                    Room(room.x0, y_cut, room.x1, room.y1, "room")
                    if band == "north"
                    else Room(room.x0, room.y0, room.x1, y_cut, "room")
                )
                if band == "north":
                    room.y1 = y_cut
                else:
                    room.y0 = y_cut
                line = _WallLine("x", y_cut, room.x0, room.x1, [])
                door_on(line, room.x0, room.x1, False)
                walls.append(line)
                rooms.append(inner)
            rooms.append(room)
            if k > 0 and rng.random() < cfg.p_neighbour_door:
                prev = band_rooms[k - 1]
                lo, hi = max(prev.y0, room.y0), min(prev.y1, room.y1)
                line = next(w for w in walls if w.axis == "y" and w.coord == room.x0 and w.lo == b0)
                if hi - lo > cfg.door_width[1] + 0.8:
                    door_on(line, lo, hi, False)
    return rooms, walls, doors


def _wall_prisms(walls: list[_WallLine], ceiling: float) -> list[tuple]:
    """Wall lines -> prisms ``(cx, cy, hx, hy, yaw, z0, z1, kind)``: pieces and lintels."""
    t = WALL_THICKNESS / 2.0
    out = []
    for line in walls:
        openings = sorted(line.openings)
        pieces, lintels = [], []
        start = line.lo - t
        for lo, hi, height in openings:
            pieces.append((start, lo))
            if height < ceiling:
                lintels.append((lo, hi, height))
            start = hi
        pieces.append((start, line.hi + t))
        for a, b in pieces:
            if b - a > 1e-6:
                out.append(_axis_prism(line, a, b, -0.01, ceiling + 0.01, PRISM_WALL))
        for a, b, height in lintels:
            out.append(_axis_prism(line, a, b, height, ceiling + 0.01, PRISM_LINTEL))
    return out


def _axis_prism(line: _WallLine, a: float, b: float, z0: float, z1: float, kind: int) -> tuple:
    t = WALL_THICKNESS / 2.0
    c, h = (a + b) / 2.0, (b - a) / 2.0
    if line.axis == "x":
        return (c, line.coord, h, t, 0.0, z0, z1, kind)
    return (line.coord, c, t, h, 0.0, z0, z1, kind)


def _prism_footprint(p: tuple | np.ndarray, margin: float = 0.0) -> np.ndarray:
    """``(4, 2)`` corners of a prism's rectangle, counter-clockwise, grown by ``margin``."""
    cx, cy, hx, hy, yaw = p[:5]
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64) * [hx + margin, hy + margin]
    return local @ np.array([[c, s], [-s, c]]) + [cx, cy]


def _overlaps(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quads ``(4, 2)``."""
    for poly in (a, b):
        for i in range(4):
            e = poly[(i + 1) % 4] - poly[i]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def _furnish(
    rng: np.random.Generator, room: Room, cfg: SceneConfig, doors: list, ceiling: float
) -> list[tuple]:
    """Furniture and pillars of one room, kept clear of the doorways and of each other."""
    inner = (
        room.x0 + WALL_THICKNESS / 2,
        room.y0 + WALL_THICKNESS / 2,
        room.x1 - WALL_THICKNESS / 2,
        room.y1 - WALL_THICKNESS / 2,
    )
    keep_out = [
        np.array([[dx - 1.1, dy - 1.1], [dx + 1.1, dy - 1.1], [dx + 1.1, dy + 1.1], [dx - 1.1, dy + 1.1]])
        for dx, dy in doors
    ]
    placed: list[np.ndarray] = []
    out: list[tuple] = []

    def try_place(p: tuple, margin: float) -> bool:
        quad = _prism_footprint(p)
        grown = _prism_footprint(p, margin)
        if (
            quad[:, 0].min() < inner[0]
            or quad[:, 0].max() > inner[2]
            or quad[:, 1].min() < inner[1]
            or quad[:, 1].max() > inner[3]
        ):
            return False
        if any(_overlaps(grown, k) for k in keep_out) or any(_overlaps(grown, q) for q in placed):
            return False
        placed.append(grown)
        out.append(p)
        return True

    w, d = inner[2] - inner[0], inner[3] - inner[1]
    if room.kind == "room" and room.area > 24 and rng.random() < cfg.p_pillars:
        n = int(rng.integers(1, 3))
        side = float(rng.uniform(0.3, 0.5)) / 2
        for i in range(n):
            cx = inner[0] + w * (i + 1) / (n + 1)
            cy = inner[1] + d / 2 + float(rng.uniform(-0.1, 0.1)) * d
            try_place((cx, cy, side, side, 0.0, -0.01, ceiling + 0.01, PRISM_PILLAR), 0.6)
    if room.kind == "corridor":
        n_items = int(rng.poisson(room.area * cfg.furniture_density * 0.25))
    else:
        n_items = int(rng.poisson(room.area * cfg.furniture_density))
    for _ in range(n_items):
        for _attempt in range(12):
            kind = rng.choice(["cabinet", "desk", "table", "low", "tall"], p=[0.3, 0.2, 0.2, 0.2, 0.1])
            if kind == "cabinet":
                sx, sy, h = rng.uniform(0.4, 1.2), rng.uniform(0.35, 0.6), rng.uniform(0.8, 2.0)
            elif kind == "desk":
                sx, sy, h = rng.uniform(1.0, 1.6), rng.uniform(0.6, 0.8), rng.uniform(0.7, 0.78)
            elif kind == "table":
                sx, sy, h = rng.uniform(0.8, 1.8), rng.uniform(0.7, 1.0), rng.uniform(0.7, 0.78)
            elif kind == "low":
                sx, sy, h = rng.uniform(0.4, 1.8), rng.uniform(0.4, 0.9), rng.uniform(0.25, 0.5)
            else:
                sx, sy, h = rng.uniform(0.3, 0.5), rng.uniform(0.3, 0.5), rng.uniform(1.2, 1.9)
            against_wall = kind in ("cabinet", "desk", "tall") and rng.random() < 0.8
            if against_wall:
                side = int(rng.integers(4))
                if side % 2:  # against a y = const wall: long side along x
                    yaw = 0.0
                    cx = (
                        float(rng.uniform(inner[0] + sx / 2, inner[2] - sx / 2))
                        if w > sx
                        else (inner[0] + inner[2]) / 2
                    )
                    cy = inner[1] + sy / 2 + 0.02 if side == 1 else inner[3] - sy / 2 - 0.02
                    hx, hy = sx / 2, sy / 2
                else:
                    yaw = 0.0
                    cy = (
                        float(rng.uniform(inner[1] + sx / 2, inner[3] - sx / 2))
                        if d > sx
                        else (inner[1] + inner[3]) / 2
                    )
                    cx = inner[0] + sy / 2 + 0.02 if side == 0 else inner[2] - sy / 2 - 0.02
                    hx, hy = sy / 2, sx / 2
            else:
                yaw = 0.0 if rng.random() < 0.6 else float(rng.uniform(0, math.pi))
                cx = float(rng.uniform(inner[0] + 0.5, inner[2] - 0.5))
                cy = float(rng.uniform(inner[1] + 0.5, inner[3] - 0.5))
                hx, hy = sx / 2, sy / 2
            base = (cx, cy, float(hx), float(hy), yaw)
            if kind == "table":
                if not try_place((*base, 0.0, float(h), PRISM_FURNITURE), 0.7):
                    continue
                # A table is a top slab on four legs: replace the placeholder block.
                out.pop()
                out.append((*base, float(h) - 0.04, float(h), PRISM_FURNITURE))
                c, s = math.cos(yaw), math.sin(yaw)
                for lx, ly in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                    ox, oy = lx * (hx - 0.05), ly * (hy - 0.05)
                    out.append(
                        (
                            cx + c * ox - s * oy,
                            cy + s * ox + c * oy,
                            0.025,
                            0.025,
                            yaw,
                            0.0,
                            float(h) - 0.04,
                            PRISM_FURNITURE,
                        )
                    )
                break
            if try_place((*base, 0.0, float(h), PRISM_FURNITURE), 0.7):
                break
    return out


def _lights(
    rng: np.random.Generator, room: Room, cfg: SceneConfig, palette: Palette
) -> tuple[list[tuple], tuple[float, float, float]]:
    """Ceiling panels on a grid (rooms) or a row (corridor), and the room's light colour x intensity."""
    spacing = _uniform(rng, cfg.light_spacing)
    w, d = room.x1 - room.x0, room.y1 - room.y0
    nx, ny = max(1, round(w / spacing)), max(1, round(d / spacing))
    if room.kind == "corridor":
        ny = 1
    square = rng.random() < 0.5
    hx, hy = (0.3, 0.3) if square else ((0.6, 0.15) if w >= d else (0.15, 0.6))
    intensity = palette.light_intensity * float(rng.uniform(0.85, 1.15))
    colour = palette.light_colour(rng)
    out = []
    for i in range(nx):
        for j in range(ny):
            out.append((room.x0 + w * (i + 0.5) / nx, room.y0 + d * (j + 0.5) / ny, hx, hy, 1.0))
    return out, (intensity * colour[0], intensity * colour[1], intensity * colour[2])


# ---------------------------------------------------------------------------------------- faces


def prism_faces(prisms: np.ndarray, ceiling: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Faces of ``prisms (N, 8)``.

    Returns:
        segments ``(4N, 10)``, their prism index ``(4N,)``, rects ``(R, 9)`` and their prism index
        ``(R,)`` (a top where ``z1`` is below the ceiling, a bottom where ``z0`` is above the floor).
    """
    segs, seg_owner, rects, rect_owner = [], [], [], []
    for i, p in enumerate(prisms):
        quad = _prism_footprint(p)
        z0, z1 = p[5], p[6]
        u0 = 0.0
        for k in range(4):
            a, b = quad[k], quad[(k + 1) % 4]
            e = b - a
            length = float(np.hypot(*e))
            n = np.array([e[1], -e[0]]) / length  # counter-clockwise corners: outward is to the right
            segs.append([a[0], a[1], e[0], e[1], n[0], n[1], z0, z1, length, u0 + 7.31 * i])
            seg_owner.append(i)
            u0 += length
        c, s = math.cos(p[4]), math.sin(p[4])
        if z1 < ceiling:
            rects.append([p[0], p[1], c, s, p[2], p[3], z1, 1.0, 0.0])
            rect_owner.append(i)
        if z0 > 0.0:
            rects.append([p[0], p[1], c, s, p[2], p[3], z0, -1.0, 0.0])
            rect_owner.append(i)
    return (
        np.asarray(segs, dtype=np.float64).reshape(-1, 10),
        np.asarray(seg_owner, dtype=np.int64),
        np.asarray(rects, dtype=np.float64).reshape(-1, 9),
        np.asarray(rect_owner, dtype=np.int64),
    )


def _room_map(rooms: list[Room], bounds: tuple[float, float, float, float]) -> np.ndarray:
    """Room index per cell; rooms are grown by a wall thickness so doorways belong to a room."""
    x0, y0, x1, y1 = bounds
    w, h = int(math.ceil((x1 - x0) / ROOM_CELL)) + 1, int(math.ceil((y1 - y0) / ROOM_CELL)) + 1
    out = np.full((h, w), len(rooms), dtype=np.int64)
    grow = WALL_THICKNESS
    # Corridor (index 0) last, so doorways onto it light like the corridor.
    for idx in list(range(1, len(rooms))) + [0]:
        r = rooms[idx]
        c0 = max(0, int(math.floor((r.x0 - grow - x0) / ROOM_CELL)))
        c1 = min(w, int(math.ceil((r.x1 + grow - x0) / ROOM_CELL)))
        r0 = max(0, int(math.floor((r.y0 - grow - y0) / ROOM_CELL)))
        r1 = min(h, int(math.ceil((r.y1 + grow - y0) / ROOM_CELL)))
        out[r0:r1, c0:c1] = idx
    return out


def generate_scene(seed: int, cfg: SceneConfig | None = None, palette: Palette | None = None) -> Scene:
    """A procedural floor from an integer seed (same seed and config -> identical scene).

    Args:
        seed: any non-negative integer.
        cfg: layout ranges (:class:`SceneConfig`).
        palette: the domain's colours and lighting (:class:`depth360.sim.materials.Palette`).
    """
    cfg = cfg or SceneConfig()
    palette = palette or Palette.for_domain("sim")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    ceiling = _uniform(rng, cfg.ceiling)
    rooms, walls, doors = _layout(rng, cfg, ceiling)
    prisms = _wall_prisms(walls, ceiling)
    furniture: list[tuple] = []
    lights: list[tuple] = []
    room_lights: list[list[int]] = []
    light_rgb: list[tuple] = []
    for room in rooms:
        furniture += _furnish(rng, room, cfg, doors, ceiling)
        own, rgb = _lights(rng, room, cfg, palette)
        light_rgb.append(rgb)
        room_lights.append(list(range(len(lights), len(lights) + len(own))))
        lights += own
    prisms = np.asarray(prisms + furniture, dtype=np.float64)
    kinds = prisms[:, 7].astype(np.int64)
    materials, room_mats, object_mats = make_materials(rng, palette, len(rooms), len(prisms))
    for r, (f, w, c) in zip(rooms, room_mats):
        r.floor_mat, r.wall_mat, r.ceiling_mat = int(f), int(w), int(c)
    segs, seg_owner, rects, rect_owner = prism_faces(prisms, ceiling)
    bounds = (0.0, 0.0, max(r.x1 for r in rooms), max(r.y1 for r in rooms))
    room_map = _room_map(rooms, bounds)
    panel_map = _panel_map(lights, room_map.shape, bounds)
    # Wall and lintel faces take the wall material of the room they face (both sides of a wall
    # can differ); furniture and pillars keep their own.
    wall_mats = np.asarray([r.wall_mat for r in rooms] + [rooms[0].wall_mat])
    is_wall = np.isin(kinds, [PRISM_WALL, PRISM_LINTEL])
    seg_front = segs[:, 0:2] + 0.5 * segs[:, 2:4] + 0.1 * segs[:, 4:6]
    seg_mat = np.where(
        is_wall[seg_owner], wall_mats[_lookup_room(room_map, bounds, seg_front)], object_mats[seg_owner]
    )
    rect_mat = np.where(
        is_wall[rect_owner], wall_mats[_lookup_room(room_map, bounds, rects[:, :2])], object_mats[rect_owner]
    )
    room_materials = np.asarray(
        [[r.floor_mat, r.wall_mat, r.ceiling_mat] for r in rooms] + [list(room_mats[0])]
    )
    k = max(len(x) for x in room_lights)
    n_light = len(lights)
    padded = np.full((len(rooms) + 1, k), n_light, dtype=np.int64)
    for i, idx in enumerate(room_lights):
        padded[i, : len(idx)] = idx
    light_arr = np.asarray(lights + [(0.0, 0.0, 0.0, 0.0, 0.0)], dtype=np.float64)
    light_rgb_arr = np.asarray(light_rgb + [(0.0, 0.0, 0.0)], dtype=np.float64)
    ambient = np.asarray(
        [palette.ambient * float(rng.uniform(0.85, 1.15)) for _ in rooms] + [palette.ambient]
    )
    return Scene(
        seed=int(seed),
        ceiling=float(ceiling),
        bounds=bounds,
        prisms=prisms,
        segments=torch.from_numpy(segs).float(),
        segment_material=torch.from_numpy(seg_mat),
        rects=torch.from_numpy(rects).float(),
        rect_material=torch.from_numpy(rect_mat),
        lights=torch.from_numpy(light_arr).float(),
        light_rgb=torch.from_numpy(light_rgb_arr).float(),
        room_lights=torch.from_numpy(padded),
        room_map=torch.from_numpy(room_map),
        panel_map=torch.from_numpy(panel_map),
        room_materials=torch.from_numpy(room_materials.astype(np.int64)),
        materials=materials,
        rooms=rooms,
        ambient=torch.from_numpy(ambient).float(),
    )


def _panel_map(lights: list[tuple], shape: tuple[int, int], bounds: tuple) -> np.ndarray:
    """Light-panel coverage of the room-map cells: 0 none, 1 inside a panel, 2 partly covered."""
    out = np.zeros(shape, dtype=np.int64)
    x0, y0 = bounds[0], bounds[1]
    for cx, cy, hx, hy, _ in lights:
        lo_x, hi_x = (cx - hx - x0) / ROOM_CELL, (cx + hx - x0) / ROOM_CELL
        lo_y, hi_y = (cy - hy - y0) / ROOM_CELL, (cy + hy - y0) / ROOM_CELL
        out[int(math.floor(lo_y)) : int(math.ceil(hi_y)), int(math.floor(lo_x)) : int(math.ceil(hi_x))] = 2
        out[int(math.ceil(lo_y)) : int(math.floor(hi_y)), int(math.ceil(lo_x)) : int(math.floor(hi_x))] = 1
    return out


def _lookup_room(room_map: np.ndarray, bounds: tuple, xy: np.ndarray) -> np.ndarray:
    h, w = room_map.shape
    col = np.clip(np.floor((xy[:, 0] - bounds[0]) / ROOM_CELL).astype(np.int64), 0, w - 1)
    row = np.clip(np.floor((xy[:, 1] - bounds[1]) / ROOM_CELL).astype(np.int64), 0, h - 1)
    return room_map[row, col]


def occupancy_grid(
    scene: Scene, cell: float, robot_height: float = 1.0
) -> tuple[np.ndarray, tuple[float, float]]:
    """Boolean ``(H, W)`` grid of the floor plan, True where a prism below ``robot_height`` stands.

    Returns the grid and the world coordinates of cell ``(0, 0)``'s corner. Cells outside the
    outer walls are occupied.
    """
    import cv2

    x0, y0, x1, y1 = scene.bounds
    w, h = int(math.ceil((x1 - x0) / cell)), int(math.ceil((y1 - y0) / cell))
    grid = np.zeros((h, w), dtype=np.uint8)
    for p in scene.prisms[scene.prisms[:, 5] < robot_height]:
        quad = (_prism_footprint(p) - [x0, y0]) / cell
        cv2.fillConvexPoly(grid, np.round(quad * 16).astype(np.int32), 1, lineType=cv2.LINE_8, shift=4)
    grid[0, :] = grid[-1, :] = 1
    grid[:, 0] = grid[:, -1] = 1
    return grid.astype(bool), (x0, y0)
