"""Fault injection: every way a user breaks a run ends exact, saved, or in an error naming the culprit.

Each test is one probe of issue #14 on the built-in tiny data at 64 px: interrupted and resumed
training (bit-identical to the uninterrupted run), SIGINT / SIGTERM / an exception mid-step
(``last.ckpt`` at that step, resumable), a crash mid-write (the old ``last.ckpt`` intact), corrupted
or missing files (caught at setup, all of them in one error, or one skip report), a split smaller
than a batch, a dataset rig that differs from an override, and config values of the wrong type.
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from helpers import TINY, compose_train, run_train

from depth360.checkpointing import AtomicCheckpointIO, TrainingStopped
from depth360.config_checks import ConfigError
from depth360.data import DataError, Depth360DataModule, GSSequenceDataset, SimPairsDataset
from depth360.data.io import read_image
from depth360.guards import FiniteGradients, NonFiniteGradientError, nonfinite_gradients

ROOT = Path(__file__).resolve().parents[1]

#: 4-batch epochs (the resumed runs cross an epoch boundary), the sim set cycling every 2 batches
#: (batch 4 of 8 pairs), an epoch-wise learning-rate schedule, validation at step 4 (the best
#: checkpoint beside last.ckpt), the loss logged every step.
RUN = [
    *TINY,
    "data.batch_size_sim=4",
    "test=false",
    "trainer.limit_train_batches=4",
    "trainer.val_check_interval=4",
    "trainer.check_val_every_n_epoch=null",
    "trainer.num_sanity_val_steps=0",
    "trainer.log_every_n_steps=1",
    "data.max_eval_samples=2",
    "model.optim.step_size=1",
    "model.optim.gamma=0.5",
    "callbacks.last_checkpoint.every_n_train_steps=3",
]
STEPS = 6


class Inject(L.Callback):
    """Fault injection at optimizer step ``at``: a signal before the step, or an exception mid-step."""

    def __init__(self, at: int, action: str) -> None:
        self.at, self.action = at, action

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step == self.at and self.action in ("SIGINT", "SIGTERM"):
            os.kill(os.getpid(), getattr(signal, self.action))

    def on_after_backward(self, trainer, pl_module) -> None:
        # A finite loss whose gradient is not (the way a torch.where over an inf branch fails).
        if trainer.global_step == self.at and self.action == "inf_grad":
            next(pl_module.depth_decoder.parameters()).grad.view(-1)[0] = float("inf")

    def on_before_optimizer_step(self, trainer, pl_module, optimizer) -> None:
        # After the forward and backward passes: batch-norm statistics have already moved.
        if trainer.global_step == self.at and self.action == "raise":
            raise RuntimeError("injected fault")


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)  # 2 shared cores: oversubscribed threads are many times slower
    yield
    torch.set_num_threads(before)


def _ckpt(run: Path) -> Path:
    return run / "checkpoints" / "last.ckpt"


def _load(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)


def _tensors(obj, prefix: str = ""):
    if isinstance(obj, torch.Tensor):
        yield prefix, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _tensors(v, f"{prefix}/{k}")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            yield from _tensors(v, f"{prefix}/{i}")


def final_state(path: Path) -> dict:
    """Every tensor and counter of a checkpoint that the continuation of training depends on."""
    ck = _load(path)
    state = dict(_tensors(ck["state_dict"], "model"))
    # With weight averaging the state_dict is the average; the weights training goes on from are here.
    state.update(_tensors(ck.get("current_model_state", {}), "current"))
    state.update(_tensors(ck.get("averaging_state", {}), "averaging"))
    state.update(_tensors(ck["optimizer_states"], "optimizer"))
    scalars = {
        "epoch": ck["epoch"],
        "global_step": ck["global_step"],
        "lr_schedulers": ck["lr_schedulers"],
        "optimizer_hparams": [
            [{k: v for k, v in g.items() if k != "params"} for g in o["param_groups"]]
            for o in ck["optimizer_states"]
        ],
        "data_position": ck["loops"]["fit_loop"]["state_dict"].get("combined_loader"),
    }
    return {"tensors": state, "scalars": scalars}


def assert_same_state(a: Path, b: Path) -> None:
    sa, sb = final_state(a), final_state(b)
    assert sa["scalars"] == sb["scalars"]
    assert sa["tensors"].keys() == sb["tensors"].keys()
    diff = {
        k: (sa["tensors"][k].double() - sb["tensors"][k].double()).abs().max().item() for k in sa["tensors"]
    }
    worst = max(diff, key=diff.get)
    print(f"\n{len(diff)} tensors compared, max abs difference {diff[worst]} ({worst})")
    assert diff[worst] == 0, (
        f"{sum(v > 0 for v in diff.values())} tensors differ, worst {worst}: {diff[worst]}"
    )


def loss_log(*runs: Path) -> dict[int, str]:
    """``{step: train/J}`` over the CSV logs of ``runs`` (a resumed run continues the first one's)."""
    out: dict[int, str] = {}
    for run in runs:
        for f in sorted(run.rglob("metrics.csv")):
            for row in csv.DictReader(f.open()):
                if row.get("train/J"):
                    out[int(row["step"])] = row["train/J"]
    return out


@pytest.fixture(scope="module")
def data_root(sim_cache) -> Path:
    from depth360.sim import ensure_builtin

    return ensure_builtin("tiny", cache_dir=sim_cache, progress=False).root


@pytest.fixture(scope="module")
def uninterrupted(sim_cache, module_tmp) -> Path:
    out = module_tmp / "uninterrupted"
    run_train([*RUN, f"trainer.max_steps={STEPS}"], out, sim_cache)
    return out


# ------------------------------------------------------------------------------ exact resume
def test_resume_mid_epoch_is_exact(uninterrupted, sim_cache, tmp_path):
    """3 steps (mid-epoch: epochs are 4), then ckpt_path=last.ckpt to 6 == 6 in one run, bit for bit.

    The first run never validates (validation is at step 4): its last.ckpt comes from the periodic
    save (every 3 steps), which is what a run stopped before its first validation leaves."""
    first, second = tmp_path / "first", tmp_path / "second"
    run_train([*RUN, "trainer.max_steps=3"], first, sim_cache)
    assert _load(_ckpt(first))["global_step"] == 3
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_train([*RUN, f"trainer.max_steps={STEPS}", f"ckpt_path={_ckpt(first)}"], second, sim_cache)
    assert not [w for w in caught if "not resumable" in str(w.message)]  # Lightning: a stateful loader
    assert_same_state(_ckpt(uninterrupted), _ckpt(second))
    full = loss_log(uninterrupted)
    assert sorted(full) == list(range(STEPS))
    assert loss_log(first, second) == full
    # The best-by-validation checkpoint (validation at step 4) is kept beside last.ckpt.
    assert (uninterrupted / "checkpoints" / "step000004.ckpt").is_file()


EMA = [
    "callbacks=ema",
    "callbacks.weight_averaging.decay=0.5",
    "callbacks.weight_averaging.update_starting_at_step=1",
]


class WeightsAtTest(L.Callback):
    """Saves the module's weights at the start of the test (``trainer.test`` after ``fit``)."""

    def __init__(self, out: str) -> None:
        self.out = out

    def on_test_start(self, trainer, pl_module) -> None:
        torch.save({k: v.clone() for k, v in pl_module.state_dict().items()}, self.out)


@pytest.fixture(scope="module")
def averaged(sim_cache, module_tmp) -> tuple[Path, Path]:
    """6 steps with the weights' average, then the test; returns the run and the tested weights."""
    out = module_tmp / "averaged"
    out.mkdir()
    probe = out / "tested.pt"
    extra = [
        "test=true",
        "+callbacks.probe._target_=test_faults.WeightsAtTest",
        f"+callbacks.probe.out={probe}",
    ]
    run_train([*RUN, *EMA, f"trainer.max_steps={STEPS}", *extra], out / "run", sim_cache)
    return out / "run", probe


def test_the_test_after_fit_uses_the_weights_average(averaged):
    """The best checkpoint holds the average; the test in the training process must load that, not the
    current weights (Lightning's own callback restores those, see AveragedWeights)."""
    run, probe = averaged
    best = _load(run / "checkpoints" / "step000004.ckpt")
    tested = torch.load(probe, weights_only=True)
    floats = [k for k, v in best["state_dict"].items() if v.is_floating_point()]
    assert all(torch.equal(tested[k], best["state_dict"][k]) for k in floats)
    assert not all(torch.equal(tested[k], best["current_model_state"][k]) for k in floats)


def test_resume_with_weight_averaging_is_exact(averaged, sim_cache, tmp_path):
    """With the weights' moving average on, a checkpoint holds the average (what validation and the
    test use) and the current weights, and resuming continues both: 3 + 3 steps == 6, bit for bit."""
    whole, first, second = averaged[0], tmp_path / "first", tmp_path / "second"
    ck = _load(_ckpt(whole))
    averaged_state, current = ck["state_dict"], ck["current_model_state"]
    assert averaged_state.keys() == current.keys()
    moved = [k for k, v in averaged_state.items() if v.is_floating_point() and not torch.equal(v, current[k])]
    assert moved, "the checkpoint's state_dict is the current weights, not their average"
    assert int(ck["averaging_state"]["n_averaged"]) == STEPS - 1  # updates from step index 1 on
    run_train([*RUN, *EMA, "trainer.max_steps=3"], first, sim_cache)
    run_train([*RUN, *EMA, f"trainer.max_steps={STEPS}", f"ckpt_path={_ckpt(first)}"], second, sim_cache)
    assert_same_state(_ckpt(whole), _ckpt(second))


@pytest.mark.parametrize(
    ("action", "at", "saved_step", "code"),
    [("SIGINT", 4, 5, 130), ("SIGTERM", 1, 2, 143), ("raise", 2, 2, None), ("inf_grad", 2, 2, None)],
    ids=["sigint", "sigterm", "exception-mid-step", "non-finite-gradient"],
)
def test_interrupt_leaves_last_ckpt_at_that_step(
    uninterrupted, sim_cache, tmp_path, action, at, saved_step, code
):
    """A signal during step ``at`` finishes that step and saves it; an exception mid-step saves the
    state of the last finished step, and so does a non-finite gradient (FiniteGradients raises before
    the optimizer step would write NaN into the weights). Either way the resumed run ends identical to
    the uninterrupted one."""
    stopped, resumed = tmp_path / "stopped", tmp_path / "resumed"
    inject = [
        "+callbacks.inject._target_=test_faults.Inject",
        f"+callbacks.inject.at={at}",
        f"+callbacks.inject.action={action}",
    ]
    expected = TrainingStopped if code else NonFiniteGradientError if action == "inf_grad" else RuntimeError
    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN in a background job
    with pytest.raises(expected) as info:
        run_train([*RUN, f"trainer.max_steps={STEPS}", *inject], stopped, sim_cache)
    if code:
        assert info.value.code == code and f"at step {saved_step}" in str(info.value)
    if action == "inf_grad":
        assert re.search(
            rf"step {at}: non-finite gradients in 1 parameter tensors: depth_decoder\.\S+ \(1 of \d+\)",
            str(info.value),
        )
    assert signal.getsignal(signal.SIGINT) is before  # the handler is put back
    ck = _ckpt(stopped)
    assert _load(ck)["global_step"] == saved_step
    assert all(torch.isfinite(t).all() for _, t in _tensors(_load(ck)["state_dict"]) if t.is_floating_point())
    run_train([*RUN, f"trainer.max_steps={STEPS}", f"ckpt_path={ck}"], resumed, sim_cache)
    assert_same_state(_ckpt(uninterrupted), _ckpt(resumed))
    assert loss_log(stopped, resumed) == loss_log(uninterrupted)


def test_crash_mid_write_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    io = AtomicCheckpointIO()
    target = tmp_path / "last.ckpt"
    io.save_checkpoint({"step": 1, "w": torch.ones(3)}, target)

    def crash(obj, fh, *args, **kwargs):
        fh.write(b"PK\x03\x04 half a checkpoint")
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", crash)
    with pytest.raises(OSError, match="disk full"):
        io.save_checkpoint({"step": 2, "w": torch.zeros(3)}, target)
    monkeypatch.undo()
    assert _load(target)["step"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["last.ckpt"]  # no temporary file left


# ------------------------------------------------------------------------------ bad data at setup
def _copy(data_root: Path, tmp_path: Path) -> tuple[Path, Path]:
    gs, pairs = tmp_path / "gs", tmp_path / "pairs"
    shutil.copytree(data_root / "gs", gs)
    shutil.copytree(data_root / "pairs", pairs)
    return gs, pairs


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _dm(gs: Path, pairs: Path, **kw) -> Depth360DataModule:
    args = {"lens_size": (64, 64), "batch_size_real": 2, "batch_size_sim": 2, "num_workers": 0, **kw}
    return Depth360DataModule(real_root=str(gs), sim_root=str(pairs), **args)


def test_every_bad_file_is_reported_at_setup(data_root, tmp_path):
    """Truncated JPEG, corrupt PNG, wrongly sized image, missing depth: one error at setup, all named."""
    gs, pairs = _copy(data_root, tmp_path)
    jpeg = gs / "train_000" / "images" / "000003.jpg"
    _truncate(jpeg)
    sized = gs / "train_001" / "images" / "000002.jpg"
    import cv2

    cv2.imwrite(str(sized), np.zeros((10, 20, 3), np.uint8))
    env = next(p for p in pairs.iterdir() if p.name.startswith("train"))
    rgb = sorted((env / "rgb").iterdir())
    rgb[0].write_bytes(b"\x89PNG\r\n\x1a\n not really a png")
    _truncate(rgb[1])
    next((env / "depth").iterdir()).unlink()
    with pytest.raises(DataError) as info:
        _dm(gs, pairs).setup("fit")
    msg = str(info.value)
    assert f"{jpeg}: truncated JPEG file" in msg and "split 'train'" in msg
    assert f"{sized}: wrong image size 20x10, expected 64x32 (W x H)" in msg
    assert "2 problems found at setup" in msg  # both GS frames in one error (the sim set is next)
    with pytest.raises(DataError) as info:
        SimPairsDataset(pairs, "train", (64, 64))
    msg = str(info.value)
    assert f"{rgb[0]}: corrupt image: no PNG image header" in msg and "missing depth for frame" in msg
    assert f"{rgb[1]}: truncated PNG file (the file ends before its IEND chunk)" in msg
    # A frame read at run time (predict, a file changed after setup) is checked the same way.
    with pytest.raises(DataError, match=rf"{jpeg}: truncated JPEG file"):
        read_image(jpeg)


def test_skip_mode_reports_every_skipped_sample(data_root, sim_cache, tmp_path):
    """on_error=skip: a truncated frame and a NaN velocity row are dropped, each reported by reason -
    in the log, results.json and the dashboard metric; the dataset's rig drives the model."""
    gs, pairs = _copy(data_root, tmp_path)
    _truncate(gs / "train_000" / "images" / "000003.jpg")
    vel = gs / "train_001" / "velocities.csv"
    rows = vel.read_text().splitlines()
    parts = rows[3].split(",")
    rows[3] = ",".join([*parts[:2], "nan", parts[3]])
    vel.write_text("\n".join(rows) + "\n")
    header = gs / "dataset.yaml"
    header.write_text(
        header.read_text().replace("h_cam: 0.57", "h_cam: 1.5").replace("l_cam: 0.12", "l_cam: 0.5")
    )
    out = tmp_path / "run"
    results = run_train(
        [
            *TINY,
            "data.on_error=skip",
            f"data.real_root={gs}",
            f"data.sim_root={pairs}",
            "test=false",
            "trainer.max_steps=1",
            "trainer.num_sanity_val_steps=0",
            "trainer.limit_val_batches=0",
        ],
        out,
        sim_cache,
    )
    record = json.loads((out / "results.json").read_text())["data_skipped"]
    assert record["count"] == 2 and results["data/skipped_at_setup"] == 2
    assert any("000003.jpg: truncated JPEG file" in s for s in record["samples"])
    assert any(
        "velocities.csv: line 4: non-finite velocity field(s) ['v'] of frame 2" in s
        for s in record["samples"]
    )
    assert set(record["by_reason"]) == {
        "truncated JPEG file",
        "non-finite velocity field(s) of frame",
    }
    metrics = next(out.rglob("metrics.csv")).read_text()
    assert "data/skipped_at_setup" in metrics
    # Rig: dataset.yaml's, not the model default's.
    assert _load(_ckpt(out))["hyper_parameters"]["rig"] == {
        "h_cam": 1.5,
        "l_cam": 0.5,
        "back_offset": [0.0, 0.0, 0.0],
    }


def test_a_split_smaller_than_a_batch_is_an_error(data_root, tmp_path):
    gs, pairs = data_root / "gs", data_root / "pairs"
    dm = _dm(gs, pairs, batch_size_real=17)
    dm.setup("fit")
    with pytest.raises(DataError) as info:
        dm.train_dataloader()
    msg = str(info.value)
    assert f"{gs} (split 'train'): 16 usable training sample(s), fewer than one batch of 17" in msg
    assert "data.batch_size_real" in msg


def test_rig_override_that_differs_from_the_data(data_root, sim_cache, tmp_path, monkeypatch):
    gs = tmp_path / "gs"
    shutil.copytree(data_root / "gs", gs)
    header = gs / "dataset.yaml"
    header.write_text(header.read_text().replace("h_cam: 0.57", "h_cam: 1.5"))
    common = [
        *TINY,
        f"data.real_root={gs}",
        "test=false",
        "trainer.max_steps=1",
        "trainer.limit_val_batches=0",
    ]
    override = "model.rig={h_cam: 0.57, l_cam: 0.12}"
    with pytest.raises(DataError) as info:
        run_train([*common, override], tmp_path / "error", sim_cache)
    msg = str(info.value)
    assert "model.rig" in msg and "'h_cam': 0.57" in msg and "'h_cam': 1.5" in msg and str(header) in msg
    # Opted in: a warning with both values, and the override drives the model and the data.
    # The warning is read at its call site: other tests' logging setups (Hydra's job logging) may
    # raise logger levels or stop propagation, which would hide a record from any handler.
    import depth360.train as train_module

    messages: list[str] = []
    monkeypatch.setattr(train_module.log, "warning", lambda fmt, *args: messages.append(fmt % args))
    run_train([*common, override, "rig_mismatch=warn", "trainer.max_steps=0"], tmp_path / "warn", sim_cache)
    assert any("'h_cam': 0.57" in m and "'h_cam': 1.5" in m for m in messages)


def test_gs_header_rig_of_the_wrong_type(data_root, tmp_path):
    gs = tmp_path / "gs"
    shutil.copytree(data_root / "gs", gs)
    header = gs / "dataset.yaml"
    header.write_text(header.read_text().replace("h_cam: 0.57", "h_cam: high"))
    with pytest.raises(
        DataError, match=rf"{header}: field 'rig.h_cam' must be a number \(metres\), got 'high'"
    ):
        GSSequenceDataset(gs, "train")


# ------------------------------------------------------------------------------ config errors
@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("trainer.max_steps=abc", "trainer.max_steps: expected int, got 'abc' (str)"),
        ("data.lens_size=64", "data.lens_size: expected a list of int, got 64 (int)"),
        ("data.batch_size_real=abc", "data.batch_size_real: expected int, got 'abc' (str)"),
    ],
)
def test_wrong_types_name_the_key(sim_cache, tmp_path, override, message):
    from depth360.train import run_and_collect

    with pytest.raises(ConfigError) as info:
        run_and_collect(compose_train([*TINY, override], tmp_path, sim_cache))
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "model.optim.lr=fast",
            r"'fast' of type 'str' could not be converted to Float\s+full_key: model.optim.lr",
        ),
        ("loss.lamda_pose=1", r"Key 'lamda_pose' not in 'LossConfig'\s+full_key: loss.lamda_pose"),
        ("camera.n_segments=many", r"could not be converted to Integer\s+full_key: camera.n_segments"),
    ],
)
def test_schema_sections_reject_bad_values_at_composition(tmp_path, override, message):
    """loss, camera and the model's optim / augment / evaluation are structured configs
    (depth360.schemas): a misspelt key or a value of the wrong type fails when the config is
    composed, naming the key and the schema."""
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException) as info:
        compose_train([*TINY, override], tmp_path)
    assert re.search(message, str(info.value.__cause__)), str(info.value.__cause__)


def test_unwritable_output_dir_and_unreadable_ckpt_path(uninterrupted, sim_cache, tmp_path):
    from depth360.train import run_and_collect

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(
        ConfigError, match=rf"paths.output_dir: cannot write the run folder {blocker / 'run'}"
    ):
        run_and_collect(compose_train(TINY, blocker / "run", sim_cache))
    truncated = tmp_path / "truncated.ckpt"
    data = _ckpt(uninterrupted).read_bytes()
    truncated.write_bytes(data[: len(data) // 3])
    cfg = compose_train([*TINY, f"ckpt_path={truncated}"], tmp_path / "run", sim_cache)
    with pytest.raises(ConfigError, match=rf"ckpt_path: {truncated} is not a readable PyTorch checkpoint"):
        run_and_collect(cfg)
    cfg = compose_train([*TINY, f"ckpt_path={tmp_path / 'nope.ckpt'}"], tmp_path / "run", sim_cache)
    with pytest.raises(ConfigError, match="ckpt_path: no such checkpoint file"):
        run_and_collect(cfg)


def test_cli_config_error_is_one_line(sim_cache, tmp_path):
    env = {**os.environ, "DEPTH360_CACHE": str(sim_cache)}
    cmd = [sys.executable, "train.py", *TINY, "trainer.max_steps=abc", f"hydra.run.dir={tmp_path}"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "depth360.train: error: trainer.max_steps: expected int, got 'abc' (str)" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_cli_unusable_run_dir_is_one_line(tmp_path):
    """hydra.run.dir is made by Hydra before the job starts: checked first, one line, no traceback."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cmd = [sys.executable, "train.py", f"hydra.run.dir={blocker}/run"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"hydra.run.dir: cannot create the run folder {blocker}/run ({blocker} is a file" in proc.stderr


def test_nonfinite_gradients_names_each_bad_parameter():
    net = torch.nn.Sequential(torch.nn.Linear(3, 2), torch.nn.Linear(2, 1))
    net(torch.ones(4, 3)).sum().backward()
    assert nonfinite_gradients(net.named_parameters()) == []
    net[1].weight.grad[0, 1] = float("nan")
    net[0].bias.grad[:] = float("-inf")
    net[1].bias.grad = None  # no gradient: not a finding
    assert nonfinite_gradients(net.named_parameters()) == [("0.bias", 2, 2), ("1.weight", 1, 2)]
    net[0].bias.grad[:] = 3e38  # finite entries whose sum overflows: not a finding
    net[1].weight.grad.zero_()
    assert nonfinite_gradients(net.named_parameters()) == []


def test_finite_gradients_stands_aside_under_a_grad_scaler():
    """fp16 mixed precision: inf gradients are the GradScaler's signal to skip the step and lower its
    scale, not an error; without a scaler (fp32, bf16) they are."""
    from types import SimpleNamespace

    net = torch.nn.Linear(2, 1)
    net.weight.grad = torch.tensor([[float("inf"), 0.0]])
    scaled = SimpleNamespace(precision_plugin=SimpleNamespace(scaler=object()), global_step=7)
    FiniteGradients().on_before_optimizer_step(scaled, net, None)
    plain = SimpleNamespace(precision_plugin=SimpleNamespace(scaler=None), global_step=7)
    with pytest.raises(NonFiniteGradientError, match=r"step 7: .* weight \(1 of 2\)"):
        FiniteGradients().on_before_optimizer_step(plain, net, None)
