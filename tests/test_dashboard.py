"""The W&B dashboard: a few offline training steps, read back from the run's ``.wandb`` file.

Checks what lands in the run: every loss term, the learning rate, the image panels every step
(``model.log_images_every_n_steps=1``) with their media files, the config, and the test-metric
table; and that the panel hook is a cheap no-op without W&B and silent off rank 0.
"""

from __future__ import annotations

import json
import struct
import time
from pathlib import Path
from types import SimpleNamespace

import hydra
import numpy as np
import pytest
import torch
from helpers import TINY, compose_train, run_train
from PIL import Image

PANELS = {"input", "depth", "reconstructions", "blend_choice", "footprint", "camera"}
TERMS = {"J_bimg", "J_depth", "J_fcl", "J_lbl", "J_pose", "J_sm"}


# ---------------------------------------------------------------------------------------- .wandb
def wandb_records(path: Path):
    """The protobuf records of a ``run-<id>.wandb`` file (W&B's LevelDB-style log: 32 KiB blocks of
    chunks with a 7-byte header - CRC32C, length, type full/first/middle/last)."""
    from wandb.proto import wandb_internal_pb2 as pb

    data = path.read_bytes()
    assert data[:4] == b":W&B", "not a W&B transaction log"
    pos, block, buf = 7, 32768, b""
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:  # block trailer
            pos += left
            continue
        _crc, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        if pos + 7 + length > len(data):  # still being written
            break
        chunk = data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind == 1:
            payload = chunk
        elif kind == 2:
            buf = chunk
            continue
        elif kind == 3:
            buf += chunk
            continue
        elif kind == 4:
            payload = buf + chunk
        else:
            continue
        record = pb.Record()
        record.ParseFromString(payload)
        yield record


def _nest(items) -> dict:
    out: dict = {}
    for item in items:
        keys = list(item.nested_key) or [item.key]
        d = out
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = json.loads(item.value_json)
    return out


def read_offline_run(run_dir: Path, timeout: float = 60.0) -> dict:
    """History rows, config and summary of a finished offline run folder.

    ``wandb.finish()`` can return before W&B's service has written the last blocks of the log, so
    this waits for the run's exit record.
    """
    (log,) = run_dir.glob("run-*.wandb")
    deadline = time.monotonic() + timeout
    while True:
        records = list(wandb_records(log))
        if any(r.WhichOneof("record_type") == "exit" for r in records) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    history, config, summary = [], {}, {}
    for rec in records:
        kind = rec.WhichOneof("record_type")
        if kind == "history":
            history.append(_nest(rec.history.item))
        elif kind == "run":
            config.update({u.key: json.loads(u.value_json) for u in rec.run.config.update})
        elif kind == "config":
            config.update({u.key: json.loads(u.value_json) for u in rec.config.update})
        elif kind == "summary":
            summary.update(_nest(rec.summary.update))
    return {"history": history, "config": config, "summary": summary}


# ---------------------------------------------------------------------------------------- the run
def test_wandb_offline_run_has_losses_lr_panels_config_and_table(sim_cache, tmp_path):
    import wandb

    overrides = [o for o in TINY if not o.startswith("logger=")] + [
        "logger=default",  # W&B (offline) + CSV
        "trainer.max_steps=2",
        "trainer.log_every_n_steps=1",
        "trainer.val_check_interval=2",
        "trainer.num_sanity_val_steps=0",
        "data.max_eval_samples=2",
        "model.log_images_every_n_steps=1",
        "test_ckpt=last",
    ]
    try:
        run_train(overrides, tmp_path, sim_cache)
    finally:
        wandb.finish()  # flush the offline run (a no-op when the job closed it already)
    (run_dir,) = (tmp_path / "wandb").glob("offline-run-*")
    run = read_offline_run(run_dir)
    rows = run["history"]
    logged = set().union(*rows)

    # Every loss term separately, the total and the learning rate.
    assert {f"train/{t}" for t in TERMS} | {"train/J"} <= logged
    # One curve per parameter group: the networks and the camera (the default global lens trains at
    # model.optim.camera_lr_scale = 20 times the networks' rate, conf/camera_optim/learned_global.yaml).
    for group, rate in (("networks", 1e-4), ("camera", 20 * 1e-4)):
        lr = [r[f"lr-Adam/{group}"] for r in rows if f"lr-Adam/{group}" in r]
        assert lr and all(v == pytest.approx(rate) for v in lr), group

    # The panels at every step (0 and 1), as image media with their files on disk.
    steps = sorted(r["trainer/global_step"] for r in rows if "panels/input" in r)
    assert steps == [0, 1]
    for r in rows:
        if "panels/input" not in r:
            continue
        assert {k.split("/", 1)[1] for k in r if k.startswith("panels/")} == PANELS | {"point_cloud"}
        # The fused 360-degree cloud as a W&B 3D object: points ahead of the camera (front lens) and
        # behind it (back lens), coloured.
        cloud_media = r["panels/point_cloud"]
        assert cloud_media["_type"] == "object3D-file"
        cloud_file = run_dir / "files" / cloud_media["path"]
        cloud = np.asarray(json.loads(cloud_file.read_text()), dtype=np.float64)
        assert cloud.ndim == 2 and cloud.shape[1] == 6 and len(cloud) > 1000 and np.isfinite(cloud).all()
        assert (cloud[:, 3:] >= 0).all() and (cloud[:, 3:] <= 255).all() and cloud[:, 3:].std() > 0
        l_cam = 0.12  # the simulator's rig (conf/sim/config.yaml)
        assert (cloud[:, 0] > l_cam).mean() > 0.3 and (cloud[:, 0] < l_cam).mean() > 0.3
        for name in PANELS:
            media = r[f"panels/{name}"]
            assert media["_type"] == "image-file"
            img = np.asarray(Image.open(run_dir / "files" / media["path"]))
            assert img.ndim == 3 and img.shape[2] in (3, 4) and img.std() > 0, name
            if name in ("input", "depth", "blend_choice", "footprint"):
                assert img.shape[:2] == (64, 2 * 64 + 2), name  # front | back at 64 x 64
            if name == "reconstructions":
                assert img.shape[:2] == (2 * 64 + 2, 2 * 64 + 2)  # A^f, A^b x B^f, B^b
        assert "true lens" in r["panels/camera"].get("caption", "")  # the dataset knows its lens

    # The whole resolved config.
    config = run["config"]
    assert config["task_name"] == "train" and config["seed"] == 0
    assert config["loss"]["lambda_floor"] == 0.1 and config["model"]["log_images_every_n_steps"] == 1

    # The test metrics: logged values and the table at the end.
    assert "test/sim/abs_rel" in logged and "test/sim/abs_rel_ms" in logged
    tables = [r["test/metrics_table"] for r in rows if "test/metrics_table" in r]
    assert tables and tables[-1]["_type"] == "table-file"
    table = json.loads((run_dir / "files" / tables[-1]["path"]).read_text())
    assert table["columns"][:3] == ["row", "set", "mode"] and "abs_rel" in table["columns"]
    sets = {(row[1], row[2]) for row in table["data"]}
    assert {("sim", "raw"), ("sim", "median-scaled"), ("real", "raw")} <= sets
    sim_raw = next(row for row in table["data"] if row[1:3] == ["sim", "raw"])
    abs_rel = sim_raw[table["columns"].index("abs_rel")]
    last_logged = [r["test/sim/abs_rel"] for r in rows if "test/sim/abs_rel" in r][-1]
    assert abs_rel == pytest.approx(last_logged, rel=1e-5)
    assert run["summary"]["report/row"] == "train"


# ---------------------------------------------------------------------------------------- the hook
@pytest.fixture(scope="module")
def step(sim_cache, tmp_path_factory):
    """A module, a real batch and the extras of its real_losses (no trainer)."""
    cfg = compose_train(TINY, tmp_path_factory.mktemp("panels"), sim_cache)
    dm = hydra.utils.instantiate(cfg.data, _convert_="all")
    dm.setup("fit")
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    batch = {"real": next(iter(dm.train_dataloader()))["real"]}
    with torch.no_grad():
        _, extras = model.real_losses(batch["real"])
    return model, batch, extras


class _Untouchable(dict):
    def __getitem__(self, key):
        raise AssertionError("the panels were computed")

    get = __contains__ = __getitem__


def test_panels_are_a_noop_without_wandb(step, tmp_path):
    from lightning.pytorch.loggers import CSVLogger

    from depth360.dashboard import log_training_panels

    model, batch, _ = step
    model._trainer = SimpleNamespace(loggers=[CSVLogger(tmp_path)], is_global_zero=True)
    try:
        log_training_panels(model, batch, _Untouchable())  # a logger, but not W&B
        model._trainer = None
        log_training_panels(model, batch, _Untouchable())  # no trainer at all
    finally:
        model._trainer = None


def test_panels_log_on_global_rank_zero_only(step, tmp_path):
    from lightning.pytorch.loggers import WandbLogger

    from depth360.dashboard import log_training_panels

    model, batch, extras = step
    calls = []
    logger = WandbLogger(save_dir=str(tmp_path), offline=True)
    logger.log_metrics = lambda metrics, step=None: calls.append((metrics, step))  # no W&B run needed
    try:
        model._trainer = SimpleNamespace(loggers=[logger], is_global_zero=False, global_step=0)
        log_training_panels(model, batch, extras)
        assert calls == []
        model._trainer = SimpleNamespace(loggers=[logger], is_global_zero=True, global_step=0)
        log_training_panels(model, batch, extras)
    finally:
        model._trainer = None
    assert len(calls) == 1
    metrics, logged_step = calls[0]
    assert {k.split("/", 1)[1] for k in metrics} == PANELS | {"point_cloud"} and logged_step == 0


def test_panel_content(step):
    from depth360.dashboard import FOOTPRINT, training_panels

    model, batch, extras = step
    panels = training_panels(model, batch, extras)
    mask = batch["real"]["mask"][0, :, 0].numpy()  # (L, h, w)
    # The blend choice colours exactly the pixels inside the mask M, per lens.
    choice, _ = panels["panels/blend_choice"]
    for lens in range(2):
        part = choice[:, lens * 66 : lens * 66 + 64]
        assert ((part.sum(-1) > 0) == mask[lens]).all()
    # The footprint panel paints exactly the J_fcl GT pixels.
    foot, caption = panels["panels/footprint"]
    painted = (foot[:, :64] == (np.array(FOOTPRINT) * 255).astype(np.uint8)).all(-1)
    gt = extras["footprint"][0][0, 0].numpy()
    assert gt.any() and (painted == gt).all()
    assert f"{int(sum(int(f[0].sum()) for f in extras['footprint']))} pixels" in caption
    # The depth panel is the network's depth: nearer pixels are brighter (inverse depth).
    depth_img, _ = panels["panels/depth"]
    depth = model.depth_at_input_size(extras["disp"][:1])[0, 0]
    inside = torch.from_numpy(mask[0])
    near = depth <= depth[inside].quantile(0.2)
    far = depth >= depth[inside].quantile(0.8)
    brightness = torch.from_numpy(depth_img[:, :64].astype(np.float32).sum(-1))
    assert brightness[near & inside].mean() > brightness[far & inside].mean()


def test_dashboard_callback_draws_every_n_steps_from_the_step_outputs(step, monkeypatch):
    import depth360.dashboard as dashboard

    model, batch, extras = step
    drawn = []
    monkeypatch.setattr(dashboard, "log_training_panels", lambda m, b, e, cache, at: drawn.append((e, at)))
    callback = dashboard.DashboardPanels(every_n_steps=2)
    for global_step in range(5):
        trainer = SimpleNamespace(global_step=global_step)
        callback.on_train_batch_start(trainer, model, batch, 0)
        callback.on_train_batch_end(trainer, model, {"loss": torch.zeros(()), "extras": extras}, batch, 0)
    assert [at for _, at in drawn] == [0, 2, 4] and all(e is extras for e, _ in drawn)
    # None: the module's log_images_every_n_steps (0 here: never).
    assert dashboard.DashboardPanels().period(model) == 0
    with pytest.raises(ValueError, match="every_n_steps"):
        dashboard.DashboardPanels(every_n_steps=-1)
