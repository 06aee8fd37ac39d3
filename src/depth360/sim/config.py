"""The simulator's configuration: composition (base + preset + overrides), checks, and the typed spec.

The Hydra app (``python -m depth360.sim``) and :func:`depth360.sim.ensure_builtin` read the same
files, ``conf/sim/config.yaml`` (every key and its base value) and ``conf/sim/preset/<name>.yaml``.
:func:`compose` reproduces Hydra's merge for the Python API. :func:`spec_from_config` turns a
composed config into checked dataclasses and raises ``ValueError`` naming the field and what was
expected, before anything is rendered.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, ListConfig, OmegaConf

from depth360 import CONF_DIR as PACKAGE_CONF_DIR
from depth360.cameras import Lens
from depth360.geometry import CameraRig
from depth360.sim.render import Shading
from depth360.sim.robot import RobotBody
from depth360.sim.scene import RANGE_FIELDS, SceneConfig
from depth360.sim.sensor import Sensor
from depth360.sim.trajectory import TrajectoryConfig

CONF_DIR = PACKAGE_CONF_DIR / "sim"
#: Bumped whenever the generator's output changes for the same config (part of the cache hash).
FORMAT_VERSION = 1
#: Keys that change how, not what, is generated (left out of the config hash).
RUNTIME_KEYS = ("out", "workers", "threads", "progress")
SPLITS = ("train", "val", "test")


def presets() -> list[str]:
    """Names of the presets in ``conf/sim/preset``."""
    return sorted(p.stem for p in (CONF_DIR / "preset").glob("*.yaml"))


def base_config() -> DictConfig:
    """``conf/sim/config.yaml`` without Hydra's own entries."""
    cfg = OmegaConf.load(CONF_DIR / "config.yaml")
    for key in ("defaults", "hydra"):
        cfg.pop(key, None)
    return cfg


def preset_layers(preset: str, _seen: tuple[str, ...] = ()) -> list[tuple[str, DictConfig]]:
    """The preset's file and the presets it starts from (its Hydra ``defaults`` list: other presets and
    ``_self_``), in merge order, as ``(name, config)``."""
    if preset in _seen:
        raise ValueError(f"preset {preset}: its defaults include itself ({' -> '.join((*_seen, preset))})")
    if preset not in presets():
        where = f" (in the defaults of preset {_seen[-1]})" if _seen else ""
        raise ValueError(f"preset: expected one of {presets()}, got {preset!r}{where}")
    cfg = OmegaConf.load(CONF_DIR / "preset" / f"{preset}.yaml")
    defaults = list(cfg.pop("defaults", None) or ["_self_"])
    if "_self_" not in defaults:
        defaults.append("_self_")
    layers: list[tuple[str, DictConfig]] = []
    for entry in defaults:
        if entry == "_self_":
            layers.append((preset, cfg))
        else:
            layers += preset_layers(str(entry), (*_seen, preset))
    return layers


def compose(preset: str = "default", overrides: dict[str, Any] | None = None) -> DictConfig:
    """Base config + preset + overrides (dotted keys such as ``"domains.real.frames"`` or nested dicts).

    Raises:
        ValueError: unknown preset or key.
    """
    names = presets()
    if preset not in names:
        raise ValueError(f"preset: expected one of {names}, got {preset!r}")
    cfg = base_config()
    for name, layer in preset_layers(preset):
        check_keys(layer, cfg, where=f"preset {name}")
        cfg = OmegaConf.merge(cfg, layer)
    for key, value in (overrides or {}).items():
        if OmegaConf.select(cfg, key, default="__missing__") == "__missing__":
            raise ValueError(
                f"{key}: unknown config key; expected one of the keys in {CONF_DIR / 'config.yaml'}"
            )
        if isinstance(value, dict):
            check_keys(OmegaConf.create(value), OmegaConf.select(cfg, key), where=key, prefix=key + ".")
            OmegaConf.update(cfg, key, value, merge=True)
        else:
            OmegaConf.update(cfg, key, value, merge=False)
    return cfg


def check_keys(cfg: DictConfig, reference: DictConfig, *, where: str = "config", prefix: str = "") -> None:
    """Every key of ``cfg`` must exist in ``reference`` (recursively)."""
    for key in cfg:
        name = f"{prefix}{key}"
        if key not in reference:
            known = ", ".join(sorted(str(k) for k in reference))
            raise ValueError(f"{name}: unknown config key in {where}; expected one of: {known}")
        if isinstance(cfg[key], DictConfig) and isinstance(reference[key], DictConfig):
            check_keys(cfg[key], reference[key], where=where, prefix=name + ".")


def config_hash(cfg: DictConfig) -> str:
    """sha256 of the content config (runtime keys removed) and :data:`FORMAT_VERSION`."""
    data = OmegaConf.to_container(cfg, resolve=True)
    for key in RUNTIME_KEYS:
        data.pop(key, None)
    blob = json.dumps({"format_version": FORMAT_VERSION, "config": data}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


# ------------------------------------------------------------------------------------ the spec


@dataclass(frozen=True)
class DomainSpec:
    """One image domain (``sim`` or ``real``)."""

    name: str
    scenes: dict[str, int]
    frames: int
    stride: int
    shading: Shading
    contrast: float
    sensor: Sensor | None
    depth_format: str = "png16_mm"
    write_sequences: bool = False


@dataclass(frozen=True)
class KittiSpec:
    enabled: bool
    date: str
    drives: dict[str, int]
    frames: int
    width: int
    height: int
    supersample: int
    domain: str
    cam_height: float
    cam_forward: float
    baseline: float
    lidar: dict[str, float]


@dataclass(frozen=True)
class SimSpec:
    """A checked simulator configuration."""

    name: str
    seed: int
    lens_size: int
    supersample: int
    front: Lens
    back: Lens
    rig: CameraRig
    body: RobotBody
    scene: SceneConfig
    trajectory: TrajectoryConfig
    sectors: int
    domains: dict[str, DomainSpec]
    kitti: KittiSpec
    workers: int
    threads: int
    progress: bool
    #: ``workers: auto``: :func:`depth360.sim.generate.process_count` picks the number of processes.
    auto_workers: bool = False


def _number(
    value: Any, field: str, *, low: float | None = None, high: float | None = None, integer: bool = False
) -> float:
    ok_type = (
        isinstance(value, int) and not isinstance(value, bool) if integer else isinstance(value, (int, float))
    )
    if not ok_type or (not integer and not math.isfinite(float(value))):
        raise ValueError(f"{field}: expected {'an integer' if integer else 'a finite number'}, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"{field}: expected a value in [{low}, {high}], got {value!r}")
    return int(value) if integer else float(value)


def _lens(cfg: DictConfig, field: str) -> Lens:
    try:
        center = tuple(float(c) for c in cfg.center)
        if len(center) != 2:
            raise ValueError(f"center: expected [cx, cy], got {list(cfg.center)}")
        lens = Lens.from_fov(
            str(cfg.family),
            _number(cfg.fov_deg, "fov_deg", low=1.0, high=359.0),
            circle_radius=_number(cfg.circle_radius, "circle_radius", low=1e-3, high=10.0),
            center=center,  # type: ignore[arg-type]
            aspect=_number(cfg.aspect, "aspect", low=0.1, high=10.0),
            k=tuple(float(c) for c in cfg.k),
        )
    except (ValueError, TypeError) as err:
        raise ValueError(f"{field}.{err}") from None
    if abs(lens.cx) > 0.5 or abs(lens.cy) > 0.5:
        raise ValueError(
            f"{field}.center: expected a principal point within 0.5 of the image centre, got {center}"
        )
    if lens.half_fov < math.radians(45):
        raise ValueError(f"{field}.fov_deg: expected a fisheye of at least 90 deg, got {lens.fov_deg}")
    return lens


def _splits(cfg: DictConfig, field: str) -> dict[str, int]:
    check_keys(cfg, OmegaConf.create({s: 0 for s in SPLITS}), where=field, prefix=field + ".")
    out = {s: _number(cfg.get(s, 0), f"{field}.{s}", low=0, high=2999, integer=True) for s in SPLITS}
    return out  # type: ignore[return-value]


def _range(value: Any, field: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple, ListConfig)) or len(value) != 2:
        raise ValueError(f"{field}: expected a range [low, high], got {value!r}")
    return (_number(value[0], field), _number(value[1], field))


def spec_from_config(cfg: DictConfig) -> SimSpec:
    """Check a composed config and build its :class:`SimSpec` (ValueError naming the field)."""
    check_keys(cfg, base_config())
    lens_size = _number(cfg.image.lens_size, "image.lens_size", low=8, high=1024, integer=True)
    ss = _number(cfg.image.supersample, "image.supersample", low=1, high=4, integer=True)
    front, back = _lens(cfg.camera.front, "camera.front"), _lens(cfg.camera.back, "camera.back")
    offset = tuple(float(x) for x in cfg.rig.back_offset)
    try:
        rig = CameraRig(
            _number(cfg.rig.h_cam, "rig.h_cam", low=0.05, high=2.0),
            _number(cfg.rig.l_cam, "rig.l_cam", low=-1, high=1),
            offset,
        )
    except ValueError as err:
        raise ValueError(f"rig.{err}") from None
    body = RobotBody(
        base_radius=_number(cfg.robot.base_radius, "robot.base_radius"),
        base_height=_number(cfg.robot.base_height, "robot.base_height"),
        mast_radius=_number(cfg.robot.mast_radius, "robot.mast_radius", low=0.001, high=0.2),
        mast_top=_number(cfg.robot.mast_top, "robot.mast_top"),
    )
    body.validate(rig)
    s = cfg.scene
    scene = SceneConfig(
        **{k: _range(s[k], f"scene.{k}") for k in RANGE_FIELDS},
        furniture_density=_number(s.furniture_density, "scene.furniture_density"),
        p_wide_opening=_number(s.p_wide_opening, "scene.p_wide_opening"),
        p_neighbour_door=_number(s.p_neighbour_door, "scene.p_neighbour_door"),
        p_pillars=_number(s.p_pillars, "scene.p_pillars"),
        p_inner_room=_number(s.p_inner_room, "scene.p_inner_room"),
    )
    scene.validate()
    t = cfg.trajectory
    traj = TrajectoryConfig(**{k: _number(t[k], f"trajectory.{k}") for k in t})
    traj.validate()
    # The robot must pass the narrowest doorway (and corridor) with its clearance.
    need = 2 * (traj.robot_radius + traj.clearance) + 0.1
    if need > scene.door_width[0]:
        raise ValueError(
            f"trajectory.robot_radius: a robot of radius {traj.robot_radius} m with clearance "
            f"{traj.clearance} m needs doorways of at least {need:.2f} m; expected scene.door_width >= that, "
            f"got {list(scene.door_width)}"
        )
    if traj.robot_radius < body.base_radius:
        raise ValueError(
            "trajectory.robot_radius: expected at least the body radius "
            f"robot.base_radius = {body.base_radius}, "
            f"got {traj.robot_radius}"
        )
    sectors = _number(cfg.render.sectors, "render.sectors", low=16, high=8192, integer=True)
    domains = {}
    for name in ("sim", "real"):
        d = cfg.domains[name]
        f = f"domains.{name}"
        shading = Shading(
            reflection=_number(d.reflection, f"{f}.reflection", low=0.0, high=1.0),
            exposure=_number(d.exposure, f"{f}.exposure", low=1e-3, high=100.0),
            sectors=sectors,
        )
        shading.validate(f)
        sensor = None
        if "sensor" in d:
            sc = d.sensor
            sensor = Sensor(
                **{k: _number(sc[k], f"{f}.sensor.{k}", low=0.0) for k in sc if k != "jpeg_quality"},
                jpeg_quality=_number(
                    sc.jpeg_quality, f"{f}.sensor.jpeg_quality", low=0, high=100, integer=True
                ),
            )
            sensor.validate(f"{f}.sensor")
        depth_format = str(d.get("depth_format", "png16_mm"))
        if depth_format not in ("png16_mm", "npy_m"):
            raise ValueError(f"{f}.depth_format: expected 'png16_mm' or 'npy_m', got {depth_format!r}")
        domains[name] = DomainSpec(
            name=name,
            scenes=_splits(d.scenes, f"{f}.scenes"),
            frames=_number(d.frames, f"{f}.frames", low=2, high=100000, integer=True),
            stride=_number(d.get("stride", 1), f"{f}.stride", low=1, high=100, integer=True),
            shading=shading,
            contrast=_number(d.contrast, f"{f}.contrast", low=0.0, high=5.0),
            sensor=sensor,
            depth_format=depth_format,
            write_sequences=bool(d.get("write_sequences", False)),
        )
    k = cfg.kitti
    if str(k.domain) not in domains:
        raise ValueError(f"kitti.domain: expected 'sim' or 'real', got {k.domain!r}")
    kitti = KittiSpec(
        enabled=bool(k.enabled),
        date=str(k.date),
        drives=_splits(k.drives, "kitti.drives"),
        frames=_number(k.frames, "kitti.frames", low=3, high=100000, integer=True),
        width=_number(k.width, "kitti.width", low=16, high=4096, integer=True),
        height=_number(k.height, "kitti.height", low=8, high=4096, integer=True),
        supersample=_number(k.supersample, "kitti.supersample", low=1, high=4, integer=True),
        domain=str(k.domain),
        cam_height=_number(k.cam_height, "kitti.cam_height", low=0.2, high=2.3),
        cam_forward=_number(k.cam_forward, "kitti.cam_forward", low=-1.0, high=1.0),
        baseline=_number(k.baseline, "kitti.baseline", low=0.0, high=1.0),
        lidar={key: float(_number(k.lidar[key], f"kitti.lidar.{key}")) for key in k.lidar},
    )
    if kitti.lidar["height"] >= scene.ceiling[0] or kitti.cam_height >= scene.ceiling[0]:
        raise ValueError(
            f"kitti.cam_height: expected the camera and lidar below the lowest ceiling {scene.ceiling[0]} m"
        )
    if not -90 < kitti.lidar["fov_down"] < kitti.lidar["fov_up"] < 90:
        raise ValueError("kitti.lidar.fov_down: expected -90 < fov_down < fov_up < 90 degrees")
    workers_value = cfg.workers
    cores = os.cpu_count() or 1
    if workers_value == "auto":
        workers = cores
    else:
        workers = _number(workers_value, "workers", low=1, high=cores, integer=True)
    return SimSpec(
        name=str(cfg.name),
        seed=_number(cfg.seed, "seed", low=0, high=2**31 - 1, integer=True),
        lens_size=lens_size,
        supersample=ss,
        front=front,
        back=back,
        rig=rig,
        body=body,
        scene=scene,
        trajectory=traj,
        sectors=sectors,
        domains=domains,
        kitti=kitti,
        workers=workers,
        threads=_number(cfg.threads, "threads", low=1, high=cores, integer=True),
        progress=bool(cfg.progress),
        auto_workers=workers_value == "auto",
    )
