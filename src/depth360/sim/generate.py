"""Dataset generation: jobs (one per scene or drive), workers, the output folder and the cache.

Output folder ``<out>``::

    depth360_sim.json    marker: status (incomplete | complete), preset, config hash, resolved config
    pairs/               depth360-simpairs, the ``sim`` domain (RGB + GT depth)
    gs/                  depth360-gs, the ``real`` domain (sequences; depth for evaluation only)
    gs_sim/              depth360-gs of the ``sim`` domain (only with domains.sim.write_sequences)
    kitti/               KITTI-raw-style drives, calibration files and ``splits/{train,val,test}_files.txt``

Scene seeds are ``seed * 100000 + domain offset + split offset + index``, so the scenes of every
domain and split are disjoint, and a job's output depends only on its seed and the config (not on
the number of workers or the order jobs run in).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from depth360.sim import writers
from depth360.sim.config import RUNTIME_KEYS, SPLITS, SimSpec, compose, config_hash, spec_from_config
from depth360.sim.kitti import KittiRig, PinholeRenderer, lidar_scan, write_calib
from depth360.sim.materials import Palette, noise_tile
from depth360.sim.render import FisheyeRenderer
from depth360.sim.robot import RigRays, rig_rays
from depth360.sim.scene import Scene, generate_scene
from depth360.sim.sensor import SensorRun, to_uint8, vignette
from depth360.sim.trajectory import plan_run

MARKER = "depth360_sim.json"
SUBDIRS = ("pairs", "gs", "gs_sim", "kitti")
_DOMAIN_OFFSET = {"sim": 0, "real": 10000, "kitti": 20000}
_SPLIT_OFFSET = {"train": 0, "val": 3000, "test": 6000}


@dataclass(frozen=True)
class BuiltinPaths:
    """Roots of a generated dataset (each a loader-ready layout of docs/data_layout.md)."""

    root: Path
    gs_root: Path
    pairs_root: Path
    kitti_root: Path
    gs_sim_root: Path | None = None


@dataclass(frozen=True)
class Job:
    """One scene (``sim``, ``real``) or one drive (``kitti``)."""

    kind: str
    split: str
    index: int
    seed: int

    @property
    def name(self) -> str:
        return f"{self.split}_{self.index:03d}"


def scene_seed(base_seed: int, kind: str, split: str, index: int) -> int:
    """The seed of a job's scene (disjoint across domains and splits)."""
    return base_seed * 100000 + _DOMAIN_OFFSET[kind] + _SPLIT_OFFSET[split] + index


def make_jobs(spec: SimSpec) -> list[Job]:
    jobs = []
    for kind in ("real", "sim"):
        for split in SPLITS:
            jobs += [
                Job(kind, split, i, scene_seed(spec.seed, kind, split, i))
                for i in range(spec.domains[kind].scenes[split])
            ]
    if spec.kitti.enabled:
        n = 0
        for split in SPLITS:
            for i in range(spec.kitti.drives[split]):
                jobs.append(Job("kitti", split, n, scene_seed(spec.seed, "kitti", split, i)))
                n += 1
    return jobs


def job_frames(spec: SimSpec, job: Job) -> int:
    if job.kind == "kitti":
        return spec.kitti.frames
    return spec.domains[job.kind].frames


#: Below this many rendered megapixels, ``workers: auto`` renders in this process. Each spawned worker
#: imports torch before its first frame: measured on 2 cores, the tiny preset took 5.5 s in one process
#: and 24 s with two (9.7 s and 31 s at 128 px, 8 rendered megapixels).
SERIAL_BELOW_MPIX = 50.0


def rendered_mpix(spec: SimSpec, jobs: list[Job]) -> float:
    """Megapixels the jobs render, supersampling included (both lenses; KITTI's one camera)."""
    fisheye = 2 * (spec.lens_size * spec.supersample) ** 2
    kitti = spec.kitti.width * spec.kitti.height * spec.kitti.supersample**2
    return sum(job_frames(spec, j) * (kitti if j.kind == "kitti" else fisheye) for j in jobs) / 1e6


def process_count(spec: SimSpec, jobs: list[Job]) -> int:
    """Rendering processes: ``workers`` (at most one per job), or with ``workers: auto`` one for a
    small dataset, where starting the processes would cost more than it saves."""
    if spec.auto_workers and rendered_mpix(spec, jobs) < SERIAL_BELOW_MPIX:
        return 1
    return max(1, min(spec.workers, len(jobs)))


def kitti_drive(spec: SimSpec, job: Job) -> str:
    return f"{spec.kitti.date}_drive_{job.index + 1:04d}_sync"


# ----------------------------------------------------------------------------------- the worker


def _rig_rays(spec: SimSpec) -> RigRays:
    return _cached_rig_rays(spec.front, spec.back, spec.rig, spec.lens_size, spec.supersample, spec.body)


@lru_cache(maxsize=4)
def _cached_rig_rays(*args) -> RigRays:
    return rig_rays(*args)


def palette(spec: SimSpec, domain: str) -> Palette:
    return Palette.for_domain(domain, contrast=spec.domains[domain].contrast)


def build_scene(spec: SimSpec, domain: str, seed: int) -> Scene:
    return generate_scene(seed, spec.scene, palette(spec, domain))


def kitti_rig(spec: SimSpec) -> KittiRig:
    k, lid = spec.kitti, spec.kitti.lidar
    return KittiRig(
        k.width, k.height, k.cam_height, k.cam_forward, k.baseline, lid["height"], lid["behind_cam"],
        int(lid["beams"]), int(lid["azimuths"]), lid["fov_up"], lid["fov_down"], lid["min_range"],
    )  # fmt: skip


def run_job(spec: SimSpec, job: Job, out: Path, tick: Callable[[int], None] | None = None) -> int:
    """Render and write one job; returns its number of frames."""
    tick = tick or (lambda n: None)
    if job.kind == "kitti":
        return _kitti_job(spec, job, out, tick)
    dom = spec.domains[job.kind]
    scene = build_scene(spec, job.kind, job.seed)
    rays = _rig_rays(spec)
    renderer = FisheyeRenderer(rays, dom.shading)
    tile = noise_tile(palette(spec, job.kind).tile_seed)
    cam = writers.camera_dict(spec.front, spec.back, spec.rig, spec.lens_size)
    if job.kind == "sim":
        n_run = dom.frames * dom.stride
        run = plan_run(scene, n_run, spec.trajectory, job.seed)
        env = out / "pairs" / job.name
        seq = out / "gs_sim" / job.name if dom.write_sequences else None
        ext = ".png" if dom.depth_format == "png16_mm" else ".npy"
        writers.write_json(env / "camera.json", cam)
        if seq is not None:
            _write_run_files(seq, run, cam)
        for i in range(n_run):
            keep = i % dom.stride == 0
            if not keep and seq is None:
                continue
            frame = renderer.render(scene, tuple(run.poses[i]), tile)
            rgb = to_uint8(frame.image)
            depth, floor = frame.depth.numpy(), frame.floor.numpy()
            if keep:
                k = i // dom.stride
                writers.write_rgb(env / "rgb" / f"{k:06d}.png", rgb)
                writers.write_depth(env / "depth" / f"{k:06d}{ext}", depth)
                writers.write_mask(env / "floor" / f"{k:06d}.png", floor)
                tick(1)
            if seq is not None:
                writers.write_rgb(seq / "images" / f"{i:06d}.png", rgb)
                writers.write_depth(seq / "depth" / f"{i:06d}.png", depth)
                writers.write_mask(seq / "floor" / f"{i:06d}.png", floor)
        return dom.frames
    run = plan_run(scene, dom.frames, spec.trajectory, job.seed)
    seq = out / "gs" / job.name
    _write_run_files(seq, run, cam)
    sensor = SensorRun(dom.sensor, _vignette(spec, dom.sensor.vignetting), job.seed)
    ext = ".jpg" if dom.sensor.jpeg_quality > 0 else ".png"
    for i in range(dom.frames):
        frame = renderer.render(scene, tuple(run.poses[i]), tile)
        writers.write_rgb(
            seq / "images" / f"{i:06d}{ext}",
            sensor.capture(frame.radiance, dom.shading.exposure),
            dom.sensor.jpeg_quality,
        )
        writers.write_depth(seq / "depth" / f"{i:06d}.png", frame.depth.numpy())
        writers.write_mask(seq / "floor" / f"{i:06d}.png", frame.floor.numpy())
        tick(1)
    return dom.frames


def _vignette(spec: SimSpec, strength: float) -> torch.Tensor:
    return _cached_vignette((spec.front, spec.back), spec.lens_size, strength)


@lru_cache(maxsize=4)
def _cached_vignette(*args) -> torch.Tensor:
    return vignette(*args)


def _write_run_files(seq: Path, run, cam: dict) -> None:
    seq.mkdir(parents=True, exist_ok=True)
    writers.write_velocities(seq / "velocities.csv", run.times, run.v, run.omega)
    writers.write_poses(seq / "poses.csv", run.poses)
    writers.write_json(seq / "camera.json", cam)


def _kitti_job(spec: SimSpec, job: Job, out: Path, tick: Callable[[int], None]) -> int:
    k = spec.kitti
    dom = spec.domains[k.domain]
    rig = kitti_rig(spec)
    scene = build_scene(spec, k.domain, job.seed)
    tile = noise_tile(palette(spec, k.domain).tile_seed)
    renderer = PinholeRenderer(rig, dom.shading, k.supersample)
    run = plan_run(scene, k.frames, spec.trajectory, job.seed)
    drive = out / "kitti" / k.date / kitti_drive(spec, job)
    sensor = None
    if dom.sensor is not None:
        flat = torch.ones(rig.height, rig.width)  # no fisheye vignetting on the pinhole
        sensor = SensorRun(dom.sensor, flat, job.seed)
    for i in range(k.frames):
        pose = tuple(run.poses[i])
        radiance, _ = renderer.render(scene, pose, tile)
        rgb = sensor.capture(radiance, dom.shading.exposure) if sensor else to_uint8(renderer.image(radiance))
        writers.write_rgb(drive / "image_02" / "data" / f"{i:010d}.png", rgb)
        pts = lidar_scan(rig, scene, pose, tile, dom.shading.sectors)
        path = drive / "velodyne_points" / "data" / f"{i:010d}.bin"
        path.parent.mkdir(parents=True, exist_ok=True)
        pts.tofile(path)
        tick(1)
    return k.frames


# ------------------------------------------------------------------------------ orchestration


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def tune_allocator() -> None:
    """Let glibc keep freed buffers in the heap instead of returning them to the OS.

    The renderer allocates many short-lived 0.1-1 MB tensors per frame; by default glibc serves
    them with fresh ``mmap`` pages that are page-faulted in again every time. Called only in
    processes the simulator owns (its workers, its CLI), as it changes the process's allocator.
    """
    if sys.platform != "linux":
        return
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    libc.mallopt(-3, 256 << 20)  # M_MMAP_THRESHOLD
    libc.mallopt(-1, 512 << 20)  # M_TRIM_THRESHOLD


def _worker_init(threads: int) -> None:
    tune_allocator()
    torch.set_num_threads(threads)


def _worker_run(spec: SimSpec, job: Job, out: str) -> int:
    return run_job(spec, job, Path(out))


def read_marker(out: Path) -> dict | None:
    path = out / MARKER
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return {"status": "corrupt"}


def prepare_output(out: Path, cfg: DictConfig, digest: str) -> bool:
    """Check ``out`` before anything is written; True if it already holds this dataset, complete.

    Raises:
        ValueError: ``out`` holds another dataset, another config, or unrelated files.
    """
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: expected a folder, got the file {out}")
    marker = read_marker(out) if out.exists() else None
    if marker is None:
        if out.exists() and any(out.iterdir()):
            found = ", ".join(sorted(p.name for p in out.iterdir())[:5])
            raise ValueError(
                f"out: {out} is not empty and holds no depth360.sim dataset (found {found}); "
                "expected an empty or missing folder -- refusing to overwrite it"
            )
        return False
    if marker.get("config_hash") != digest:
        raise ValueError(
            f"out: {out} holds a depth360.sim dataset of another config "
            f"(preset {marker.get('preset')!r}, hash "
            f"{str(marker.get('config_hash'))[:12]}); expected hash {digest[:12]} (preset {cfg.name!r}). "
            "Delete the folder or choose another output folder / cache_dir"
        )
    if marker.get("status") == "complete":
        return True
    for sub in SUBDIRS:  # our own partial output of this very config: start again
        shutil.rmtree(out / sub, ignore_errors=True)
    return False


def paths(out: Path, spec: SimSpec) -> BuiltinPaths:
    return BuiltinPaths(
        root=out,
        gs_root=out / "gs",
        pairs_root=out / "pairs",
        kitti_root=out / "kitti",
        gs_sim_root=out / "gs_sim" if spec.domains["sim"].write_sequences else None,
    )


def generate(cfg: DictConfig, out: str | Path, *, progress: bool | None = None) -> BuiltinPaths:
    """Generate the dataset of a composed config into ``out`` (a no-op if it is already complete).

    Everything is checked (config, output folder, that the first scene fits a run) before rendering.
    """
    spec = spec_from_config(cfg)
    out = Path(out).expanduser().resolve()
    digest = config_hash(cfg)
    jobs = make_jobs(spec)
    if prepare_output(out, cfg, digest):
        return paths(out, spec)
    if jobs:
        first = jobs[0]
        with torch_threads(spec.threads):
            plan_run(
                build_scene(spec, first.kind if first.kind != "kitti" else spec.kitti.domain, first.seed),
                2,
                spec.trajectory,
                first.seed,
            )
    out.mkdir(parents=True, exist_ok=True)
    marker = {
        "format": "depth360-sim",
        "status": "incomplete",
        "preset": spec.name,
        "config_hash": digest,
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    for key in RUNTIME_KEYS:
        marker["config"].pop(key, None)
    writers.write_json(out / MARKER, marker)
    _write_roots(out, spec, jobs)
    total = sum(job_frames(spec, j) for j in jobs)
    show = spec.progress if progress is None else progress
    workers = process_count(spec, jobs)
    with tqdm(total=total, desc=f"depth360.sim {spec.name}", unit="frame", disable=not show) as bar:
        if workers == 1:
            with torch_threads(spec.threads):
                for job in jobs:
                    run_job(spec, job, out, bar.update)
        else:
            order = sorted(jobs, key=lambda j: -job_frames(spec, j))
            ctx = get_context("spawn")
            with ProcessPoolExecutor(
                workers, mp_context=ctx, initializer=_worker_init, initargs=(spec.threads,)
            ) as pool:
                futures = {pool.submit(_worker_run, spec, job, str(out)): job for job in order}
                for fut in as_completed(futures):
                    bar.update(fut.result())
    marker["status"] = "complete"
    writers.write_json(out / MARKER, marker)
    return paths(out, spec)


def _write_roots(out: Path, spec: SimSpec, jobs: list[Job]) -> None:
    """Dataset files above the sequences: dataset.yaml, the rigid mask, split lists, KITTI calibration."""
    mask = _rig_rays(spec).mask.numpy()
    names = {
        kind: {s: [j.name for j in jobs if j.kind == kind and j.split == s] for s in SPLITS}
        for kind in ("sim", "real")
    }
    writers.write_dataset_yaml(out / "gs", writers.gs_dataset_yaml(spec.lens_size, spec.rig))
    writers.write_mask(out / "gs" / "mask.png", mask)
    writers.write_splits(out / "gs", names["real"])
    writers.write_dataset_yaml(
        out / "pairs", writers.pairs_dataset_yaml(spec.lens_size, spec.domains["sim"].depth_format)
    )
    writers.write_mask(out / "pairs" / "mask.png", mask)
    writers.write_splits(out / "pairs", names["sim"])
    if spec.domains["sim"].write_sequences:
        writers.write_dataset_yaml(out / "gs_sim", writers.gs_dataset_yaml(spec.lens_size, spec.rig))
        writers.write_mask(out / "gs_sim" / "mask.png", mask)
        writers.write_splits(out / "gs_sim", names["sim"])
    if spec.kitti.enabled:
        kroot = out / "kitti"
        write_calib(kroot / spec.kitti.date, kitti_rig(spec))
        lines = {s: [] for s in SPLITS}
        for job in (j for j in jobs if j.kind == "kitti"):
            drive = f"{spec.kitti.date}/{kitti_drive(spec, job)}"
            # Frames with both neighbours, as monodepth2's loaders expect.
            lines[job.split] += [f"{drive} {i} l" for i in range(1, spec.kitti.frames - 1)]
        writers.write_splits(kroot, lines, suffix="_files.txt")


def default_cache_dir() -> Path:
    return Path(os.environ.get("DEPTH360_CACHE") or Path.home() / ".cache" / "depth360").expanduser()


def ensure_builtin(preset: str = "default", cache_dir: str | Path | None = None, **overrides) -> BuiltinPaths:
    """The built-in dataset of ``preset``, generated into the cache the first time.

    Args:
        preset: a name in ``conf/sim/preset``.
        cache_dir: parent folder (default ``$DEPTH360_CACHE`` or ``~/.cache/depth360``).
        **overrides: config values, dotted (``**{"domains.real.frames": 50}``) or nested
            (``domains={"real": {"frames": 50}}``), e.g. ``workers=1``.

    The dataset lives in ``<cache_dir>/sim-<preset>`` (``sim-<preset>-<hash>`` with content
    overrides). A complete folder of the same config is reused; a partial one is regenerated; one
    holding another config or other files raises ``ValueError``.
    """
    cfg = compose(preset, overrides)
    folder = builtin_root(preset, cache_dir, **overrides)
    folder.parent.mkdir(parents=True, exist_ok=True)
    with _exclusive(folder.with_name(folder.name + ".lock")):  # several processes (e.g. DDP ranks) may ask
        return generate(cfg, folder)


def builtin_root(preset: str = "default", cache_dir: str | Path | None = None, **overrides) -> Path:
    """The folder :func:`ensure_builtin` uses for these arguments (nothing is generated or checked)."""
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    content = {k: v for k, v in overrides.items() if k.split(".")[0] not in RUNTIME_KEYS}
    if not content:
        return root / f"sim-{preset}"
    return root / f"sim-{preset}-{config_hash(compose(preset, overrides))[:10]}"


@contextlib.contextmanager
def _exclusive(lock: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``lock`` (a no-op where ``fcntl`` is missing)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(lock, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def load_run(seq: Path) -> dict[str, np.ndarray]:
    """Velocities and GT poses of a written sequence: ``times, v, omega, poses (F, 3)``."""
    _, vel = writers.read_csv(seq / "velocities.csv")
    _, pos = writers.read_csv(seq / "poses.csv")
    return {"times": vel[:, 1], "v": vel[:, 2], "omega": vel[:, 3], "poses": pos[:, 1:4]}
