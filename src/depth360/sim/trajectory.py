"""Teleoperation-like robot runs: reference velocities and their exact unicycle poses.

A run is planned on the scene's free space (a clearance map of the floor plan), then driven by a
smooth controller that imitates an operator: it follows a Dijkstra path to a random far goal with
pure pursuit, turns in place when the heading error is large, slows down near obstacles, adds a
slowly drifting steering bias, limits accelerations, and sometimes pauses. Commands are rounded to
``1e-6`` so that the decimal text written to ``velocities.csv`` parses back to the same floats.

The ground-truth poses are *defined* as the exact unicycle integration of the written commands
(:func:`depth360.geometry.integrate_trajectory`, each command held for one frame), so integrating
the CSV reproduces them; the controller only checks the same motion for collisions while it plans.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from depth360.geometry import compose_se2, integrate_trajectory
from depth360.sim.scene import Scene, occupancy_grid

#: Planning grid resolution (m).
PLAN_CELL = 0.1


@dataclass(frozen=True)
class TrajectoryConfig:
    """Driving behaviour.

    Attributes:
        fps: frame rate (Hz); one command per frame.
        v_max: top forward speed (m/s); the operator's cruise speed varies in ``[0.6, 1] v_max``.
        omega_max: top yaw rate (rad/s).
        accel: forward acceleration limit (m/s^2); ang_accel: yaw acceleration limit (rad/s^2).
        robot_radius: collision radius of the base (m); clearance: extra margin kept (m).
        p_pause: probability per frame of starting a short stop.
    """

    fps: float = 5.0
    v_max: float = 0.45
    omega_max: float = 0.9
    accel: float = 0.6
    ang_accel: float = 2.0
    robot_radius: float = 0.2
    clearance: float = 0.12
    p_pause: float = 0.01

    def validate(self, prefix: str = "trajectory") -> None:
        for name in ("fps", "v_max", "omega_max", "accel", "ang_accel", "robot_radius"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{prefix}.{name}: expected a positive number, got {value!r}")
        if not 0 <= self.clearance < 1.0:
            raise ValueError(f"{prefix}.clearance: expected 0 <= clearance < 1 m, got {self.clearance}")
        if not 0 <= self.p_pause < 0.5:
            raise ValueError(f"{prefix}.p_pause: expected a probability in [0, 0.5), got {self.p_pause}")
        if self.v_max / self.fps > 0.5:
            raise ValueError(
                f"{prefix}.v_max: expected at most 0.5 m per frame (v_max / fps), "
                f"got {self.v_max / self.fps:.2f}"
            )


@dataclass
class Run:
    """A robot run.

    Attributes:
        times: ``(F,)`` float64 frame times (s), ``F`` frames.
        v, omega: ``(F,)`` float64 reference velocities commanded at each frame (held until the next).
        poses: ``(F, 3)`` float64 GT robot poses ``(x, y, yaw)`` in the world (the exact unicycle
            integration of ``v, omega`` from ``poses[0]``).
    """

    times: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    poses: np.ndarray


def clearance_map(scene: Scene, cell: float = PLAN_CELL) -> tuple[np.ndarray, tuple[float, float]]:
    """Distance (m) from each cell centre to the nearest obstacle, and the grid origin."""
    occ, origin = occupancy_grid(scene, cell)
    # Cells are occupied if any part of an obstacle touches them: subtract half a cell's diagonal.
    dist = cv2.distanceTransform((~occ).astype(np.uint8), cv2.DIST_L2, 5) * cell
    return np.maximum(dist - 0.71 * cell, 0.0).astype(np.float64), origin


def _largest_component(free: np.ndarray) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(free)
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels == best


def _dijkstra(cost: np.ndarray, free: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Cost-to-goal on the 8-connected grid of ``free`` cells (inf elsewhere)."""
    h, w = free.shape
    dist = np.full((h, w), np.inf)
    dist[goal] = 0.0
    heap = [(0.0, goal[0], goal[1])]
    steps = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0)] + [
        (dr, dc, math.sqrt(2.0)) for dr in (-1, 1) for dc in (-1, 1)
    ]
    flat_cost = cost.tolist()
    flat_free = free.tolist()
    d_list = dist.tolist()
    while heap:
        d, r, c = heapq.heappop(heap)
        if d > d_list[r][c]:
            continue
        for dr, dc, length in steps:
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w and flat_free[rr][cc]:
                nd = d + length * flat_cost[rr][cc]
                if nd < d_list[rr][cc]:
                    d_list[rr][cc] = nd
                    heapq.heappush(heap, (nd, rr, cc))
    return np.asarray(d_list)


def _path(dist: np.ndarray, start: tuple[int, int]) -> list[tuple[int, int]]:
    """Steepest descent on a cost-to-goal field."""
    path = [start]
    r, c = start
    h, w = dist.shape
    for _ in range(h * w):
        if dist[r, c] == 0:
            break
        best = (dist[r, c], r, c)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and dist[rr, cc] < best[0]:
                    best = (dist[rr, cc], rr, cc)
        if best[1:] == (r, c):
            break
        r, c = best[1], best[2]
        path.append((r, c))
    return path


def _step(x: float, y: float, yaw: float, v: float, omega: float, dt: float) -> tuple[float, float, float]:
    """One exact unicycle arc (the formulas of depth360.geometry.step_motion, in plain floats)."""
    a = omega * dt
    dist = v * dt
    sinc = math.sin(a) / a if abs(a) > 1e-9 else 1.0 - a * a / 6.0
    half = 0.5 * a
    sinc_h = math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0
    dx, dy = dist * sinc, dist * half * sinc_h**2
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * dx - s * dy, y + s * dx + c * dy, yaw + a


def plan_run(scene: Scene, n_frames: int, cfg: TrajectoryConfig, seed: int) -> Run:
    """A collision-free teleoperation-like run of ``n_frames`` frames (deterministic in ``seed``).

    Raises:
        ValueError: the robot does not fit in the scene's free space (names the trajectory field).
    """
    if n_frames < 2:
        raise ValueError(f"frames: expected at least 2 frames per run, got {n_frames}")
    rng = np.random.default_rng(seed)
    clear, (gx, gy) = clearance_map(scene)
    r_safe = cfg.robot_radius + cfg.clearance
    # Drivable: where the controller may go (it keeps half the clearance); goals need the full one.
    free = _largest_component(clear > cfg.robot_radius + 0.5 * cfg.clearance)
    if free.sum() < 50:
        raise ValueError(
            f"trajectory.robot_radius: a robot of radius {cfg.robot_radius} m with clearance "
            f"{cfg.clearance} m does not fit in scene {scene.seed} (free area "
            f"{free.sum() * PLAN_CELL**2:.1f} m^2); expected a smaller "
            "robot_radius / clearance or larger scene rooms and doors"
        )
    cost = 1.0 + 0.6 / np.maximum(clear - cfg.robot_radius, 0.05)
    cells = np.argwhere(free & (clear > r_safe + 0.25))
    if len(cells) == 0:
        cells = np.argwhere(free & (clear > r_safe))
    if len(cells) == 0:
        raise ValueError(
            f"trajectory.clearance: no place in scene {scene.seed} keeps {r_safe:.2f} m from obstacles; "
            "expected a smaller robot_radius + clearance"
        )

    def world(rc: tuple[int, int]) -> tuple[float, float]:
        return gx + (rc[1] + 0.5) * PLAN_CELL, gy + (rc[0] + 0.5) * PLAN_CELL

    def clearance_at(x: float, y: float) -> float:
        c, r = int((x - gx) / PLAN_CELL), int((y - gy) / PLAN_CELL)
        if not (0 <= r < clear.shape[0] and 0 <= c < clear.shape[1]):
            return 0.0
        return float(clear[r, c])

    dt = 1.0 / cfg.fps
    start = tuple(cells[rng.integers(len(cells))])
    x, y = world(start)
    yaw = float(rng.uniform(-math.pi, math.pi))
    start_pose = None
    v = omega = 0.0
    cruise = cfg.v_max * float(rng.uniform(0.6, 1.0))
    bias = 0.0
    pause = 0
    path: list[tuple[float, float]] = []
    path_i = 0
    vs, ws = [], []
    stuck = 0
    for _frame in range(n_frames):
        if path_i >= len(path) - 1:
            here = (int((y - gy) / PLAN_CELL), int((x - gx) / PLAN_CELL))
            path = []
            for _try in range(8):
                goal = tuple(cells[rng.integers(len(cells))])
                if math.dist(world(goal), (x, y)) < 3.0:
                    continue
                dist = _dijkstra(cost, free, goal)
                if np.isfinite(dist[here]):
                    path = [world(rc) for rc in _path(dist, here)]
                    break
            path_i = 0
            cruise = cfg.v_max * float(rng.uniform(0.6, 1.0))
            if not path:
                path = [(x, y), (x, y)]
        # Pure pursuit: the first path point at least 0.5 m away.
        while path_i < len(path) - 1 and math.dist(path[path_i], (x, y)) < 0.5:
            path_i += 1
        tx, ty = path[path_i]
        if start_pose is None:  # the operator starts roughly facing the way to go
            yaw = math.atan2(ty - y, tx - x) + float(rng.normal(0.0, 0.3))
            start_pose = (x, y, yaw)
        err = math.atan2(ty - y, tx - x) - yaw
        err = (err + math.pi) % (2 * math.pi) - math.pi
        bias = 0.9 * bias + 0.1 * float(rng.normal(0.0, 0.25))
        w_ref = max(-cfg.omega_max, min(cfg.omega_max, 1.6 * err + bias))
        if abs(err) > math.radians(55):
            v_ref = 0.0
        else:
            v_ref = (
                cruise
                * math.cos(err) ** 2
                * min(1.0, max(0.0, clearance_at(x, y) - cfg.robot_radius) / 0.5 + 0.3)
            )
        if pause > 0:
            pause -= 1
            v_ref, w_ref = 0.0, 0.0
        elif rng.random() < cfg.p_pause:
            pause = int(rng.integers(2, 6))
        # Acceleration limits, then the decimal rounding the CSV keeps exactly.
        v_new = v + max(-cfg.accel * dt, min(cfg.accel * dt, v_ref - v))
        w_new = omega + max(-cfg.ang_accel * dt, min(cfg.ang_accel * dt, w_ref - omega))
        v_new, w_new = round(max(0.0, v_new), 6), round(w_new, 6)
        # Never drive into an obstacle: check the arc (and a braking distance); stop and turn instead.
        for _ in range(3):
            ok = True
            for frac in (0.5, 1.0, 1.5):
                px, py, _ = _step(x, y, yaw, v_new, w_new, dt * frac)
                if clearance_at(px, py) < cfg.robot_radius + 0.5 * cfg.clearance:
                    ok = False
                    break
            if ok:
                break
            v_new = round(v_new * 0.3, 6) if v_new > 0.02 else 0.0
        if not ok:
            v_new = 0.0
            stuck += 1
            if stuck > 5 * cfg.fps:
                path_i = len(path)  # re-plan
                stuck = 0
        vs.append(v_new)
        ws.append(w_new)
        x, y, yaw = _step(x, y, yaw, v_new, w_new, dt)
        v, omega = v_new, w_new
    times = np.asarray([float(f"{i * dt:.10g}") for i in range(n_frames)], dtype=np.float64)
    v_arr, w_arr = np.asarray(vs), np.asarray(ws)
    poses = integrate_commands(v_arr, w_arr, times, start_pose)
    worst = min(clearance_at(px, py) for px, py, _ in poses)
    if worst < cfg.robot_radius:
        raise RuntimeError(f"trajectory: run in scene {scene.seed} collides (clearance {worst:.3f} m)")
    return Run(times, v_arr, w_arr, poses)


def integrate_commands(
    v: np.ndarray, omega: np.ndarray, times: np.ndarray, start: tuple[float, float, float]
) -> np.ndarray:
    """World poses ``(F, 3)`` of commands ``(F,)`` held from each frame time to the next.

    This is the definition of the GT poses: :func:`depth360.geometry.integrate_trajectory` in float64,
    composed onto the start pose.
    """
    vt = torch.as_tensor(v[:-1], dtype=torch.float64).unsqueeze(0)
    wt = torch.as_tensor(omega[:-1], dtype=torch.float64).unsqueeze(0)
    dt = torch.as_tensor(np.diff(times), dtype=torch.float64).unsqueeze(0)
    rel = integrate_trajectory(vt, wt, dt)[0]  # (F, 3)
    s = torch.tensor(start, dtype=torch.float64).expand_as(rel)
    return compose_se2(s, rel).numpy()
