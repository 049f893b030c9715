"""What every trainer shares: the run folder and its resume check, run logging, atomic
checkpoints, the progress-bar loop and the end of a run.

* :class:`Trainer` is the skeleton: ``__init__`` checks the config (:mod:`.settings`), opens the
  run folder (a resumed run must have the saved settings but the mutable ones) and builds the
  trainer's own parts (:meth:`Trainer.build`); :meth:`Trainer.train` runs :meth:`Trainer.step`
  until :meth:`Trainer.done`, checkpointing after each step, then calls :meth:`Trainer.finish`.
  A trainer (PSO, EM-RL, PPO) writes only what is its own.
* :class:`RunLogger` is the logger side of the problem / searcher / logger split (EvoTorch
  style): it receives one status dict per record and writes it to a CSV table in the run folder
  (the authoritative log, rebuilt from the checkpoint on resume, read by the plots) and mirrors
  the numeric entries to a ``torchrl.record.loggers`` logger (TensorBoard when importable,
  else TorchRL's CSV logger).
"""
from __future__ import annotations

import contextlib
import csv
import importlib.util
import logging
import math
import signal
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from b4lc_torch.checkpoints import load_checkpoint, save_checkpoint, to_plain
from b4lc_torch.control.presets import load_config
from b4lc_torch.trainers.settings import ConfigError, RunSettings, as_dict, load_settings, mutable_keys

log = logging.getLogger("b4lc_torch.train")

CHECKPOINT_NAME = "checkpoint.pt"


# ------------------------------------------------------------------------------ run folder
def split_config(cfg: Any, settings_class: type) -> tuple[RunSettings, Any]:
    """``(run settings, trainer settings)`` of a full training config (a ``DictConfig`` or a
    mapping with the top-level keys of :class:`RunSettings` and a ``trainer`` section)."""
    cfg = to_plain(cfg, "config")
    if not isinstance(cfg, dict) or not isinstance(cfg.get("trainer"), dict):
        raise ConfigError("trainer: the config needs a 'trainer' section")
    section = cfg.pop("trainer")
    return load_settings(RunSettings, cfg, prefix=""), load_settings(settings_class, section)


def prepare_run_dir(run: RunSettings) -> tuple[Path, Path | None]:
    """``(run_dir, checkpoint to resume or None)``; refuses to clobber a finished or running
    run unless ``resume`` or ``overwrite`` is set."""
    run_dir = Path(run.run_dir)
    ck = run_dir / CHECKPOINT_NAME
    if run.resume:
        if not ck.is_file():
            raise ConfigError(f"resume: true but there is no checkpoint at {ck}")
        return run_dir, ck
    if ck.exists() and not run.overwrite:
        raise ConfigError(f"run_dir: {run_dir} already holds a checkpoint; pass resume=true to "
                          f"continue it or overwrite=true to start over")
    return run_dir, None


def check_resume_config(saved: Mapping, current: Mapping, mutable: set[str]) -> None:
    """A resumed run must use the saved trainer settings except the ``mutable`` ones
    (e.g. the iteration budget)."""
    for k in sorted((set(saved) | set(current)) - mutable):
        if saved.get(k) != current.get(k):
            raise ConfigError(f"trainer.{k}: resumed run was started with {saved.get(k)!r}, "
                              f"got {current.get(k)!r} (only {sorted(mutable)} may change on resume)")


def open_run(cfg: Any, kind: str, settings_class: type) -> tuple[RunSettings, Any, dict | None]:
    """Common start of a trainer: ``(run, settings, checkpoint or None)``.

    On resume the checkpoint must be of ``kind``, its trainer settings may differ only in the
    fields marked mutable, and its seed must equal the run's.
    """
    run, settings = split_config(cfg, settings_class)
    _, resume_from = prepare_run_dir(run)
    if resume_from is None:
        return run, settings, None
    ck = load_checkpoint(resume_from, kind=kind)
    check_resume_config(ck["config"]["trainer"], as_dict(settings), mutable_keys(settings_class))
    if ck["config"]["seed"] != run.seed:
        raise ConfigError(f"seed: resumed run was started with {ck['config']['seed']}, got {run.seed}")
    ck["resumed_from"] = str(resume_from)
    return run, settings, ck


# ------------------------------------------------------------------------------ trainer
class Interrupted(Exception):
    """A run stopped by SIGINT or SIGTERM: ``done`` of ``total`` steps completed, and the run's
    checkpoint holds the state after the last of them (``resume=true`` continues from there)."""

    def __init__(self, kind: str, step_name: str, done: int, total: int, checkpoint: Path):
        super().__init__(f"{kind} interrupted at {step_name} {done} of {total}")
        self.done, self.total, self.checkpoint = done, total, checkpoint


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM stops the block as Ctrl-C (SIGINT) does, with a KeyboardInterrupt."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt
    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: signals stay as they are
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class Trainer:
    """Skeleton of a trainer; a subclass sets :attr:`kind`, :attr:`settings_class` and
    :attr:`tables` and writes :meth:`build`, :meth:`step`, :meth:`done`, :meth:`finish` and the
    progress properties.

    ``cfg``: the full training config (``configs/train.yaml`` with ``trainer=<kind>``), a
    ``DictConfig`` or a dict. All settings are checked here, before any simulation runs.
    """

    kind: ClassVar[str]
    settings_class: ClassVar[type]
    #: CSV tables of the run: name -> columns.
    tables: ClassVar[Mapping[str, Sequence[str]]]

    def __init__(self, cfg: Any):
        self.run, self.settings, ck = open_run(cfg, self.kind, self.settings_class)
        self.seed, self.run_dir = self.run.seed, Path(self.run.run_dir)
        if self.run.experiment:
            log.info("%s run of experiment %s (configs/experiment/%s.yaml)", self.kind, self.run.experiment,
                     self.run.experiment)
        self.build(ck)
        if ck is not None:
            log.info("resuming %s from %s after %d steps", self.kind, ck["resumed_from"], self.iteration)
        self.logger = RunLogger(self.run_dir, self.tables, logger_type=self.run.logger, exp_name=self.kind,
                                history=None if ck is None else ck["history"])

    # ---- what a trainer writes
    def build(self, ck: dict | None) -> None:
        """Build the problem, the learner and their state (from ``ck`` on resume)."""
        raise NotImplementedError

    def step(self) -> dict[str, Any]:
        """One iteration / update / batch; returns a summary for the progress bar."""
        raise NotImplementedError

    def done(self) -> bool:
        raise NotImplementedError

    def finish(self) -> dict[str, Any]:
        """Figures and exports at the end; returns the run's summary."""
        raise NotImplementedError

    @property
    def iteration(self) -> int:
        """Completed iterations / updates / batches (the checkpoint's ``iteration``)."""
        raise NotImplementedError

    progress_total = property(lambda self: 0)
    #: What one step is called, and how many the run has (the interrupt line names them).
    step_name: ClassVar[str] = "iteration"
    total_steps = property(lambda self: self.progress_total)
    progress_done = property(lambda self: self.iteration)

    def trainer_state(self) -> dict[str, Any]:
        """The trainer's own checkpoint entries."""
        return {}

    def postfix(self, out: Mapping[str, Any]) -> dict[str, str]:
        """Progress-bar postfix of a :meth:`step` summary."""
        return {}

    def start(self) -> None:
        """Before the first step of this process."""

    def stop(self) -> None:
        """After the last step (also on an error), before :meth:`finish`."""

    # ---- shared
    def load_controller(self, preset: str | Path, ck: dict | None) -> dict:
        """The base controller preset; a resumed run keeps the checkpointed copy."""
        self.base_controller = str(preset if ck is None else ck.get("base_controller", preset))
        if ck is None:
            return load_config(preset)
        log.info("resuming with the checkpointed controller preset (%s)", self.base_controller)
        return ck["controller_config"]

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT_NAME

    def config_dict(self) -> dict:
        """The run's settings as the checkpoint stores them (``experiment``: the overlay)."""
        return {**as_dict(self.run), "trainer": as_dict(self.settings)}

    def state_dict(self) -> dict[str, Any]:
        return {"config": self.config_dict(), "iteration": self.iteration, "history": self.logger.state_dict(),
                "controller_config": self.base_config, "base_controller": self.base_controller,
                **self.trainer_state()}

    def save_checkpoint(self) -> Path:
        """Write ``checkpoint.pt`` atomically (:func:`~b4lc_torch.checkpoints.save_checkpoint`)."""
        return save_checkpoint(self.checkpoint_path, self.kind, self.state_dict())

    def train(self) -> dict[str, Any]:
        """Run the remaining steps, a checkpoint after each (and one of the initial state), then
        :meth:`finish`. SIGINT or SIGTERM stops the step under way and raises :class:`Interrupted`;
        the checkpoint on disk is the last completed step's."""
        total = self.progress_total
        bar = None
        try:
            try:
                with _sigterm_interrupts():  # from the first write: a signal any time after it is handled
                    if not self.checkpoint_path.is_file():
                        self.save_checkpoint()
                    bar = make_progress(total, min(self.progress_done, total), self.kind, self.run.progress)
                    self.start()
                    while not self.done():
                        out = self.step()
                        self.save_checkpoint()
                        bar.update(self.progress_done - bar.n)
                        bar.set_postfix(self.postfix(out))
            except KeyboardInterrupt:
                raise Interrupted(self.kind, self.step_name, self.iteration, self.total_steps,
                                  self.checkpoint_path) from None
            finally:
                if bar is not None:
                    bar.close()
                self.logger.close()
                self.stop()
            return self.finish()
        finally:
            self.problem.close()


def episode_seed(seed: int, index: int, batch: int, stream: int = 0) -> int:
    """Env seed of iteration/update ``index`` of a run: robot ``i`` gets ``episode_seed + i``
    (``BipedEnv`` convention). A function of ``(seed, stream, index)`` only (resume-exact),
    distinct per run seed and per ``stream`` (e.g. training vs. evaluation episodes), and
    below ``2**32 - batch`` (NumPy's RandomState range)."""
    entropy = [int(seed), int(stream), int(index)]
    state = np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint32)[0]
    return int(state) % (2**32 - int(batch))


# ------------------------------------------------------------------------------ logging
def resolve_logger_type(kind: str) -> str | None:
    if kind == "none":
        return None
    if kind == "auto":
        has_tb = (importlib.util.find_spec("tensorboard") is not None
                  and importlib.util.find_spec("torch.utils.tensorboard") is not None)
        return "tensorboard" if has_tb else "csv"
    return kind


class RunLogger:
    """CSV tables in the run folder + a mirrored ``torchrl.record.loggers`` logger.

    Args:
        run_dir: the run folder; table ``name`` goes to ``<run_dir>/<name>.csv``.
        tables: table name -> column names.
        logger_type: ``"auto"`` | ``"tensorboard"`` | ``"csv"`` | ``"none"`` (TorchRL logger).
        exp_name: TorchRL experiment name (its files go to ``<run_dir>/logs/<exp_name>``).
        history: rows already logged (from a checkpoint): the CSV files are rewritten from
            them, so a resumed run's tables hold exactly the checkpointed records.
    """

    def __init__(self, run_dir: Path, tables: Mapping[str, Sequence[str]], *, logger_type: str = "auto",
                 exp_name: str = "train", history: Mapping[str, list[dict]] | None = None):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.tables = {k: list(v) for k, v in tables.items()}
        self.history: dict[str, list[dict]] = {k: [dict(r) for r in (history or {}).get(k, [])]
                                               for k in self.tables}
        for name, cols in self.tables.items():
            with open(self.path(name), "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
                w.writeheader()
                w.writerows(self.history[name])
        self.logger = None
        kind = resolve_logger_type(logger_type)
        if kind is not None:
            from torchrl.record.loggers import get_logger

            self.logger = get_logger(kind, logger_name=str(self.run_dir / "logs"), experiment_name=exp_name)

    def path(self, table: str) -> Path:
        return self.run_dir / f"{table}.csv"

    def log(self, table: str, row: Mapping[str, Any], step: int) -> None:
        """Append ``row`` to ``table`` (CSV + history) and its numeric entries to the TorchRL
        logger as ``<table>/<column>`` at ``step``."""
        row = {k: to_plain(row.get(k)) for k in self.tables[table]}
        self.history[table].append(row)
        with open(self.path(table), "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.tables[table], extrasaction="ignore").writerow(row)
        if self.logger is not None:
            for k, v in row.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                    self.logger.log_scalar(f"{table}/{k}", float(v), step=step)

    def state_dict(self) -> dict[str, list[dict]]:
        return {k: [dict(r) for r in rows] for k, rows in self.history.items()}

    def close(self) -> None:
        if self.logger is not None:
            self.logger.shutdown()
            self.logger = None


def make_progress(total: int, initial: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, disable=not enabled, dynamic_ncols=True)
