"""The package stands alone: a wheel installed into a fresh environment outside the checkout runs the
console scripts with the configs it ships (simulate, train, predict).

Offline and fast: the wheel is built without build isolation, installed with ``--no-index --no-deps``
by this environment's pip into a new venv whose only link to this one is a path entry for the
third-party packages (torch & co., not depth360: the editable install's ``.pth`` hook is not run).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = (
    "depth360-train",
    "depth360-eval",
    "depth360-predict",
    "depth360-export",
    "depth360-sim",
    "depth360-import-theta",
)


def _run(cmd: list, cwd: Path, env: dict, timeout: float = 600) -> subprocess.CompletedProcess:
    proc = subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, (
        f"{cmd[0]} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict]:
    """A fresh venv (outside the checkout) with the wheel of this checkout installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    # Build from a copy of what the sdist holds, so the checkout gets no build/ or egg-info.
    src = tmp / "src_copy"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    shutil.copytree(ROOT / "src", src / "src", ignore=ignore)
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    env = {**os.environ, "PIP_NO_INPUT": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    pip = [sys.executable, "-m", "pip"]
    _run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", tmp / "dist", src],
        tmp,
        env,
    )
    (wheel,) = (tmp / "dist").glob("depth360-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, env)
    _run(
        [*pip, "--python", venv / "bin" / "python", "install", "--no-deps", "--no-index", "-q", wheel],
        tmp,
        env,
    )
    # Third-party packages from this environment (a plain path entry: its .pth files are not run).
    purelib = Path(sysconfig.get_paths()["purelib"])
    (site,) = (venv / "lib").glob("python*/site-packages")
    (site / "depth360_test_deps.pth").write_text(f"{purelib}\n")
    run_env = {
        **env,
        "PATH": f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}",
        "PYTHONPATH": "",
        "WANDB_MODE": "offline",
        "DEPTH360_CACHE": str(tmp / "cache"),
    }
    return venv, run_env


def test_wheel_ships_configs_and_console_scripts(installed, tmp_path):
    venv, env = installed
    for name in SCRIPTS:
        assert (venv / "bin" / name).is_file(), name
    probe = "import depth360; print(depth360.__file__); print(depth360.CONF_DIR)"
    out = _run([venv / "bin" / "python", "-c", probe], tmp_path, env).stdout.split()
    installed_at, conf = Path(out[0]), Path(out[1])
    assert ROOT not in installed_at.parents and venv in installed_at.parents  # not the checkout's
    assert (conf / "train.yaml").is_file() and (conf / "sim" / "preset" / "tiny.yaml").is_file()
    assert (conf / "experiment" / "full.yaml").is_file() and (
        conf / "import_theta" / "theta_s.yaml"
    ).is_file()


def test_installed_scripts_simulate_train_and_predict(installed, tmp_path):
    venv, env = installed
    bin_ = venv / "bin"
    sim = tmp_path / "sim"
    _run([bin_ / "depth360-sim", "preset=tiny", f"out={sim}", "workers=1", "progress=false"], tmp_path, env)
    assert (sim / "gs" / "dataset.yaml").is_file() and (sim / "pairs").is_dir()
    data = [
        "data.builtin=null",
        f"data.real_root={sim / 'gs'}",
        f"data.sim_root={sim / 'pairs'}",
        "data.lens_size=[64,64]",
        "data.num_workers=0",
        "data.batch_size_real=2",
        "data.batch_size_sim=2",
        "data.eval_batch_size=2",
        "data.max_eval_samples=2",
        "logger=csv",
        "trainer.enable_progress_bar=false",
    ]
    # One step, then the run's own test (one process start: importing torch is most of its time).
    run = tmp_path / "run"
    trained = _run(
        [
            bin_ / "depth360-train",
            *data,
            "trainer.max_steps=1",
            "trainer.num_sanity_val_steps=0",
            f"paths.output_dir={run}",
        ],
        tmp_path,
        env,
    )
    assert "Depth360 test results" in trained.stdout
    ckpt = run / "checkpoints" / "last.ckpt"
    assert ckpt.is_file()
    frames = sorted((sim / "gs" / "test_000" / "images").iterdir())[:2]
    inputs = tmp_path / "frames"
    inputs.mkdir()
    for f in frames:
        shutil.copy(f, inputs / f.name)
    out = tmp_path / "pred"
    _run(
        [bin_ / "depth360-predict", f"ckpt={ckpt}", f"input={inputs}", f"out={out}", "write.ply=false"],
        tmp_path,
        env,
    )
    assert len(list((out / "depth").glob("*.npy"))) == len(frames)
    assert (out / "camera.json").is_file()
