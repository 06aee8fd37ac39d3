"""Checkpoints that lose nothing: the latest state every N steps and on every way a run can stop.

* :class:`LatestCheckpoint` (a Lightning ``ModelCheckpoint``) keeps ``<dir>/last.ckpt`` the latest
  state: every ``every_n_train_steps`` steps, at the end of training, on an exception, and on
  SIGINT / SIGTERM. A signal lets the running step finish, saves ``last.ckpt`` at that step and stops
  the run with :class:`TrainingStopped` (exit status 128 + signal number); a second Ctrl-C stops at
  once (the state of the last finished step is saved). SIGTERM is Lightning's own flag
  (``trainer.received_sigterm``, also set under SLURM, where Lightning's SIGUSR1 handler writes its
  ``hpc_ckpt_<n>.ckpt`` and requeues the job). An exception in the middle of a step saves the state
  of the last finished step: batch-norm statistics the unfinished forward pass moved are put back.
  The best-by-validation checkpoint is a separate ``ModelCheckpoint`` (``callbacks.model_checkpoint``).
* :class:`AtomicCheckpointIO` writes every checkpoint to a temporary file in the same folder and
  renames it into place, so a crash mid-write never leaves a truncated ``last.ckpt``.
* :class:`AveragedWeights` (``callbacks=ema``): Lightning's EMA weight averaging, with the test after
  ``fit`` on the average that the checkpoint holds.
"""

from __future__ import annotations

import copy
import logging
import os
import signal
import threading
from pathlib import Path
from typing import Any

import lightning as L
import torch
from lightning.pytorch.callbacks import EMAWeightAveraging, ModelCheckpoint
from lightning.pytorch.plugins.io import TorchCheckpointIO
from lightning.pytorch.trainer.states import TrainerFn

log = logging.getLogger(__name__)

LAST_NAME = "last.ckpt"


class TrainingStopped(SystemExit):
    """Training stopped on a signal after saving ``last.ckpt`` (exit status 128 + signal number)."""

    def __init__(self, signame: str, signum: int, step: int, path: str | None) -> None:
        self.signame, self.step, self.path = signame, step, path
        resume = f"; resume with ckpt_path={path}" if path else ""
        self.message = f"training stopped by {signame} at step {step}: saved {path}{resume}"
        super().__init__(128 + signum)

    def __str__(self) -> str:
        return self.message


class AtomicCheckpointIO(TorchCheckpointIO):
    """``torch.save`` to ``.<name>.tmp-<pid>`` beside the target, fsync, then ``os.replace``."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: Any, storage_options: Any = None) -> None:
        if "://" in str(path):  # remote file systems: Lightning's own writer
            return super().save_checkpoint(checkpoint, path, storage_options)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        try:
            with open(tmp, "wb") as fh:
                torch.save(checkpoint, fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        return None


class LatestCheckpoint(ModelCheckpoint):
    """``last.ckpt`` = the latest training state (see the module docstring).

    Args:
        dirpath: checkpoint folder.
        every_n_train_steps: save every this many optimizer steps (0: only at the end, on exceptions
            and signals).
        handle_sigint: stop gracefully on Ctrl-C (finish the step, save, exit 130).
    """

    def __init__(self, dirpath: str, every_n_train_steps: int = 50, handle_sigint: bool = True) -> None:
        if not isinstance(every_n_train_steps, int) or every_n_train_steps < 0:
            raise ValueError(
                f"callbacks.last_checkpoint.every_n_train_steps: expected an integer >= 0, "
                f"got {every_n_train_steps!r}"
            )
        super().__init__(
            dirpath=dirpath,
            filename="last",
            monitor=None,
            save_top_k=0,
            save_last=True,
            every_n_train_steps=every_n_train_steps,
            enable_version_counter=False,
        )
        self.handle_sigint = handle_sigint
        self._stop: tuple[str, int] | None = None
        self._sigint_previous: Any = None
        self._buffers: list[torch.Tensor] | None = None
        self._in_step = False
        self._trained = False
        self._stop_pending = False
        self._loops_at_step_end: dict | None = None
        self._as_step_end = False

    @property
    def state_key(self) -> str:
        return "LatestCheckpoint"

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Nothing to restore: last.ckpt is always this run's folder's (no best-model bookkeeping)."""

    # ------------------------------------------------------------------ saving
    def _fitting(self, trainer: L.Trainer) -> bool:
        return (
            trainer.state.fn == TrainerFn.FITTING and not trainer.sanity_checking and not trainer.fast_dev_run
        )

    def save_latest(self, trainer: L.Trainer) -> str:
        filepath = os.path.join(self.dirpath or trainer.default_root_dir, LAST_NAME)
        self.last_model_path = filepath
        self._save_checkpoint(trainer, filepath)
        return filepath

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if self._stop_pending:  # the stop requested during the previous step (saved, logged)
            self._raise_stop(trainer)
        # Buffers (batch-norm statistics) change in the forward pass: keep a copy so that an exception
        # in the middle of this step can save the state of the last finished step.
        self._buffers = [b.detach().clone() for b in pl_module.buffers()]
        self._in_step = True

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self._in_step, self._trained = False, True
        if not self._fitting(trainer):
            return
        # The loop counters as a save here has them: what an exception in the next step saves, so
        # the resume continues with that step's counters (and logging steps) exactly.
        self._loops_at_step_end = copy.deepcopy(trainer.fit_loop.state_dict())
        step = trainer.global_step
        due = self._every_n_train_steps >= 1 and step % self._every_n_train_steps == 0
        stop = self._stop_requested(trainer)
        if (due or stop) and self._last_global_step_saved != step:
            self.save_latest(trainer)
        # Stop before the next step (or validation), once Lightning has logged this one.
        self._stop_pending = stop

    def _stop_in_validation(self, trainer) -> None:
        if trainer.state.fn != TrainerFn.FITTING or trainer.sanity_checking:
            return
        # Under DDP the ranks' validation shares may differ by a batch: no collective here; a signal
        # is agreed on at the next training batch end (or was, if pending).
        requested = self._stop_pending or (trainer.world_size == 1 and self._stop_requested(trainer))
        if requested:
            if self._trained and self._last_global_step_saved != trainer.global_step:
                self.save_latest(trainer)
            self._raise_stop(trainer)

    def on_validation_start(self, trainer, pl_module) -> None:
        self._stop_in_validation(trainer)

    def on_validation_batch_end(
        self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0
    ) -> None:
        self._stop_in_validation(trainer)

    def on_validation_end(self, trainer, pl_module) -> None:
        # Saved at this step before validation: save again, so a resume does not repeat the validation.
        if self._fitting(trainer) and self._last_global_step_saved == trainer.global_step and self._trained:
            self.save_latest(trainer)

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        pass  # steps, not epochs

    def on_train_end(self, trainer, pl_module) -> None:
        self._restore_sigint()
        if self._fitting(trainer) and self._trained and self._last_global_step_saved != trainer.global_step:
            self.save_latest(trainer)

    def on_exception(self, trainer, pl_module, exception: BaseException) -> None:
        self._restore_sigint()
        if (
            isinstance(exception, TrainingStopped | SystemExit)
            and self._last_global_step_saved == trainer.global_step
        ):
            return  # a stop on a signal: saved at this step already
        if not self._fitting(trainer) or not self._trained:
            return
        if self._last_global_step_saved == trainer.global_step:
            return
        mid_step = self._in_step and self._buffers is not None and self._loops_at_step_end is not None
        if mid_step:
            with torch.no_grad():
                for buf, saved in zip(pl_module.buffers(), self._buffers):
                    buf.copy_(saved)
        self._as_step_end = mid_step
        try:
            path = self.save_latest(trainer)
        finally:
            self._as_step_end = False
        log.error(
            "%s at step %d: saved the state of the last finished step to %s (resume with ckpt_path=%s)",
            type(exception).__name__,
            trainer.global_step,
            path,
            path,
        )

    def on_save_checkpoint(self, trainer, pl_module, checkpoint: dict[str, Any]) -> None:
        if self._as_step_end:  # saved mid-step: the state of the last finished step, counters too
            checkpoint["loops"]["fit_loop"] = self._loops_at_step_end

    # ------------------------------------------------------------------ signals
    def on_train_start(self, trainer, pl_module) -> None:
        # Installed here, after Lightning's signal connector recorded the handlers it puts back at
        # teardown (so Ctrl-C is the default again after the run).
        super().on_train_start(trainer, pl_module)
        self._stop, self._stop_pending = None, False
        if self.handle_sigint and threading.current_thread() is threading.main_thread():
            self._sigint_previous = signal.getsignal(signal.SIGINT)
            signal.signal(signal.SIGINT, self._on_sigint)

    def teardown(self, trainer, pl_module, stage: str) -> None:
        self._restore_sigint()

    def _on_sigint(self, signum, frame) -> None:
        if self._stop is not None:  # the second Ctrl-C: stop now
            self._restore_sigint()
            raise KeyboardInterrupt
        self._stop = ("SIGINT", int(signal.SIGINT))
        log.warning("SIGINT: finishing the current step, then saving last.ckpt (Ctrl-C again to stop now)")

    def _restore_sigint(self) -> None:
        if self._sigint_previous is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, self._sigint_previous)
            self._sigint_previous = None

    def _stop_requested(self, trainer: L.Trainer) -> bool:
        if self._stop is None and getattr(trainer, "received_sigterm", False):
            self._stop = ("SIGTERM", int(signal.SIGTERM))
        local = self._stop is not None
        if trainer.world_size > 1:  # every rank stops at the same step
            return bool(trainer.strategy.reduce_boolean_decision(local, all=False))
        return local

    def _raise_stop(self, trainer: L.Trainer) -> None:
        name, num = self._stop or ("SIGTERM", int(signal.SIGTERM))
        path = self.last_model_path if self._last_global_step_saved == trainer.global_step else None
        raise TrainingStopped(name, num, trainer.global_step, path)


def rename_legacy_keys(state_dict: dict, prefix: str, *args) -> None:
    """A ``load_state_dict`` pre-hook of the module: checkpoints written before the camera providers
    (depth360.cameras.providers) hold the learned camera head as ``camera_head.*``, now
    ``camera.head.*``."""
    old = prefix + "camera_head."
    for key in [k for k in state_dict if k.startswith(old)]:
        state_dict[prefix + "camera.head." + key[len(old) :]] = state_dict.pop(key)


class AveragedWeights(EMAWeightAveraging):
    """Lightning's ``EMAWeightAveraging``: validation and checkpoints use the weights' moving average.

    Lightning's callback keeps its average model after ``fit``, and on loading a checkpoint it puts the
    checkpoint's *current* weights into the module -- so ``trainer.test(ckpt_path="best")`` in the
    training process would test the last step's weights, not the average that was validated and
    selected (and that ``load_from_checkpoint`` and ``depth360.eval`` read). Only a resumed ``fit``
    restores the current weights here; every other stage keeps the checkpoint's ``state_dict``.
    """

    def on_load_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict) -> None:
        if trainer.state.fn == TrainerFn.FITTING:
            super().on_load_checkpoint(trainer, pl_module, checkpoint)
