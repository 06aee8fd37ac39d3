"""KITTI-raw-style drives: a forward pinhole camera and a spinning lidar on the robot.

Geometry (robot frame REP-103, metres): cam0 at ``(cam_forward, 0, cam_height)``, cam2 (the colour
camera written to ``image_02``) ``baseline`` to its left, the velodyne ``behind_cam`` behind cam0 at
``lidar.height``; camera axes x right, y down, z forward, velodyne axes x forward, y left, z up -- as
in KITTI. Intrinsics are monodepth2's KITTI matrix (``fx = 0.58 W``, ``fy = 1.92 H``, principal
point ``(0.5 W, 0.5 H)`` in pixels), so its fixed ``K`` is exact for these images. The calibration
files use KITTI's exact text format and the standard ``velo -> cam0 -> rect -> P_rect_02`` chain
projects the velodyne points onto the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from depth360.cameras import Lens, pixel_grid
from depth360.sim.materials import NoiseTile, shade_albedo
from depth360.sim.render import Shading, cast, surface, tone
from depth360.sim.scene import Scene
from depth360.sim.trace import azimuth_sector, build_sector_pair, build_sectors, trace

# Robot -> camera axes (x right = -y_r, y down = -z_r, z forward = x_r).
R_CAM_ROBOT = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class KittiRig:
    """Sizes and mounting of the pinhole camera and the lidar."""

    width: int
    height: int
    cam_height: float = 1.65
    cam_forward: float = 0.3
    baseline: float = 0.06
    lidar_height: float = 1.73
    lidar_behind: float = 0.27
    beams: int = 64
    azimuths: int = 1024
    fov_up: float = 2.0
    fov_down: float = -24.8
    min_range: float = 0.9

    @property
    def K(self) -> np.ndarray:
        """``(3, 3)`` pixel intrinsics (OpenCV convention: pixel centres at integers)."""
        return np.array(
            [
                [0.58 * self.width, 0.0, 0.5 * self.width],
                [0.0, 1.92 * self.height, 0.5 * self.height],
                [0, 0, 1.0],
            ]
        )

    @property
    def cam0(self) -> np.ndarray:
        return np.array([self.cam_forward, 0.0, self.cam_height])

    @property
    def cam2(self) -> np.ndarray:
        return np.array([self.cam_forward, self.baseline, self.cam_height])

    @property
    def velo(self) -> np.ndarray:
        return np.array([self.cam_forward - self.lidar_behind, 0.0, self.lidar_height])

    def lens(self) -> Lens:
        return Lens.pinhole_from_K(torch.from_numpy(self.K), self.height, self.width)

    def velo_to_cam0(self) -> tuple[np.ndarray, np.ndarray]:
        """``R (3, 3), T (3,)`` with ``p_cam0 = R p_velo + T`` (velodyne axes = robot axes)."""
        return R_CAM_ROBOT, R_CAM_ROBOT @ (self.velo - self.cam0)

    def P_rect_02(self) -> np.ndarray:
        """``(3, 4)`` rectified projection of cam2 from rectified cam0 coordinates."""
        P = np.zeros((3, 4))
        P[:, :3] = self.K
        P[:, 3] = self.K @ (R_CAM_ROBOT @ (self.cam0 - self.cam2))
        return P


def _fmt(values: np.ndarray) -> str:
    return " ".join(f"{float(v):.6e}" for v in np.asarray(values).reshape(-1))


def calib_cam_to_cam(rig: KittiRig) -> str:
    """``calib_cam_to_cam.txt`` in KITTI's format (all four cameras; 02 is the rendered one)."""
    lines = ["calib_time: 09-Jan-2012 13:57:47", f"corner_dist: {9.950000e-02:.6e}"]
    offsets = {"00": 0.0, "01": -0.54, "02": rig.baseline, "03": rig.baseline - 0.54}
    size = np.array([rig.width, rig.height], dtype=np.float64)
    for cam, off in offsets.items():
        centre = rig.cam0 + np.array([0.0, off, 0.0])
        T = R_CAM_ROBOT @ (rig.cam0 - centre)  # translation from cam0 to this camera (camera axes)
        P = np.zeros((3, 4))
        P[:, :3] = rig.K
        P[:, 3] = rig.K @ T
        lines += [
            f"S_{cam}: {_fmt(size)}",
            f"K_{cam}: {_fmt(rig.K)}",
            f"D_{cam}: {_fmt(np.zeros(5))}",
            f"R_{cam}: {_fmt(np.eye(3))}",
            f"T_{cam}: {_fmt(T)}",
            f"S_rect_{cam}: {_fmt(size)}",
            f"R_rect_{cam}: {_fmt(np.eye(3))}",
            f"P_rect_{cam}: {_fmt(P)}",
        ]
    return "\n".join(lines) + "\n"


def calib_velo_to_cam(rig: KittiRig) -> str:
    """``calib_velo_to_cam.txt`` in KITTI's format."""
    R, T = rig.velo_to_cam0()
    return (
        "\n".join(
            [
                "calib_time: 15-Mar-2012 11:37:16",
                f"R: {_fmt(R)}",
                f"T: {_fmt(T)}",
                "delta_f: 0.000000e+00 0.000000e+00",
                "delta_c: 0.000000e+00 0.000000e+00",
            ]
        )
        + "\n"
    )


def _robot_rotation(yaw: float) -> torch.Tensor:
    c, s = math.cos(yaw), math.sin(yaw)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class PinholeRenderer:
    """Renders cam2's image (and its pixel-centre Z-depth) at robot poses."""

    def __init__(self, rig: KittiRig, shading: Shading, supersample: int = 1) -> None:
        self.rig, self.shading, self.ss = rig, shading, supersample
        lens = rig.lens()
        R_rc = torch.from_numpy(R_CAM_ROBOT.T).float()  # camera -> robot axes
        sub, _ = lens.unproject(
            pixel_grid(rig.height * supersample, rig.width * supersample, dtype=torch.float64)
        )
        centre, _ = lens.unproject(pixel_grid(rig.height, rig.width, dtype=torch.float64))
        self.n_sub = sub.shape[0] * sub.shape[1]
        self.cos_axis = centre[..., 2].reshape(-1).float()
        self.dirs = torch.cat([sub.reshape(-1, 3), centre.reshape(-1, 3)]).float() @ R_rc.T
        self.azimuth = torch.atan2(self.dirs[:, 1], self.dirs[:, 0])
        fx = 2.0 * float(rig.K[0, 0]) / rig.width
        self.sub_angle = 2.0 / (fx * rig.width * supersample)

    def render(
        self, scene: Scene, pose: tuple[float, float, float], tile: NoiseTile
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(H, W, 3)`` linear radiance and ``(H, W)`` Z-depth (m) of cam2 at robot ``pose``."""
        x, y, yaw = (float(v) for v in pose)
        Rz = _robot_rotation(yaw)
        origin = torch.tensor([x, y, 0.0]) + Rz @ torch.from_numpy(self.rig.cam2).float()
        sectors, mirror = build_sector_pair(
            scene, origin, self.shading.sectors, mirror=self.shading.reflection > 0
        )
        dirs = self.dirs @ Rz.T
        sector = azimuth_sector(self.azimuth + yaw, self.shading.sectors)
        rgb, hit = cast(
            scene, tile, sectors, mirror, dirs, sector, self.sub_angle, self.shading.reflection, self.n_sub
        )
        h, w, ss = self.rig.height, self.rig.width, self.ss
        radiance = rgb.view(h, ss, w, ss, 3).mean(dim=(1, 3))
        t_c = hit.t[self.n_sub :]
        depth = torch.where(torch.isfinite(t_c), t_c * self.cos_axis, 0.0).view(h, w)
        return radiance, depth

    def image(self, radiance: torch.Tensor) -> torch.Tensor:
        return tone(radiance, self.shading.exposure)


def lidar_scan(
    rig: KittiRig, scene: Scene, pose: tuple[float, float, float], tile: NoiseTile, sectors: int
) -> np.ndarray:
    """``(N, 4)`` float32 velodyne points ``x, y, z, reflectance`` (velodyne frame) at robot ``pose``.

    An instantaneous spin: ``beams`` elevations evenly from ``fov_up`` to ``fov_down``,
    ``azimuths`` directions per beam; returns closer than ``min_range`` are dropped. Reflectance is the
    surface's albedo (luminance).
    """
    x, y, yaw = (float(v) for v in pose)
    elev = torch.deg2rad(torch.linspace(rig.fov_up, rig.fov_down, rig.beams))
    az = torch.arange(rig.azimuths) * (2 * math.pi / rig.azimuths)
    ee, aa = torch.meshgrid(elev, az, indexing="ij")
    d_velo = torch.stack(
        [torch.cos(ee) * torch.cos(aa), torch.cos(ee) * torch.sin(aa), torch.sin(ee)], -1
    ).reshape(-1, 3)
    Rz = _robot_rotation(yaw)
    origin = torch.tensor([x, y, 0.0]) + Rz @ torch.from_numpy(rig.velo).float()
    sec = build_sectors(scene, origin, sectors)
    dirs = d_velo @ Rz.T
    hit = trace(scene, sec, dirs, sector=azimuth_sector(aa.reshape(-1) + yaw, sectors))
    keep = torch.isfinite(hit.t) & (hit.t >= rig.min_range)
    surf = surface(scene, origin, dirs, hit)
    albedo = shade_albedo(scene.materials, surf.mat, surf.uv, torch.zeros_like(hit.t), tile)
    refl = (albedo * torch.tensor([0.2126, 0.7152, 0.0722])).sum(-1)
    pts = d_velo * hit.t.unsqueeze(-1)
    out = torch.cat([pts, refl.unsqueeze(-1)], -1)[keep]
    return out.numpy().astype(np.float32)


def write_calib(date_dir: Path, rig: KittiRig) -> None:
    date_dir.mkdir(parents=True, exist_ok=True)
    (date_dir / "calib_cam_to_cam.txt").write_text(calib_cam_to_cam(rig))
    (date_dir / "calib_velo_to_cam.txt").write_text(calib_velo_to_cam(rig))


def read_calib_file(path: Path) -> dict[str, np.ndarray]:
    """KITTI calibration text -> arrays (non-numeric entries such as ``calib_time`` are skipped)."""
    data: dict[str, np.ndarray] = {}
    for line in Path(path).read_text().splitlines():
        key, _, value = line.partition(":")
        try:
            data[key] = np.array([float(v) for v in value.split()])
        except ValueError:
            continue
    return data
