"""Pieces shared by the PSO and EM-RL trainers: config checks, run logging, run folders.

* :class:`ConfigError` and the ``check_*`` helpers validate a trainer config **before any
  simulation runs** and name the offending key (``trainer.n_particles: ...``).
* :class:`RunLogger` is the logger side of the problem / searcher / logger split (EvoTorch
  style): it receives one status dict per record and writes it to a CSV table in the run folder
  (the authoritative log, rebuilt from the checkpoint on resume, read by the plots) and mirrors
  the numeric entries to a ``torchrl.record.loggers`` logger (TensorBoard when importable,
  else TorchRL's CSV logger).
"""
from __future__ import annotations

import csv
import importlib.util
import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from b4lc_torch.checkpoints import load_checkpoint, to_plain
from b4lc_torch.control.presets import PRESET_SUFFIXES, preset_path
from b4lc_torch.workers import check_ray_address

log = logging.getLogger("b4lc_torch.train")

CHECKPOINT_NAME = "checkpoint.pt"
#: Top-level (non-trainer) keys of a training config and their defaults.
RUN_DEFAULTS = {"seed": 0, "run_dir": None, "resume": False, "overwrite": False,
                "logger": "auto", "progress": True, "compile": False, "ray": {"address": None}}
LOGGER_TYPES = ("auto", "tensorboard", "csv", "none")


class ConfigError(ValueError):
    """A bad training setting; the message names the key (``trainer.n_particles: ...``)."""


# ------------------------------------------------------------------------------ checks
def _fail(key: str, what: str, value: Any) -> None:
    raise ConfigError(f"{key}: {what}, got {value!r}")


def check_int(cfg: Mapping, key: str, prefix: str = "trainer", *, ge: int | None = None) -> int:
    v = cfg.get(key)
    name = f"{prefix}.{key}" if prefix else key
    if isinstance(v, bool) or not isinstance(v, int):
        _fail(name, "must be an integer" + ("" if ge is None else f" >= {ge}"), v)
    if ge is not None and v < ge:
        _fail(name, f"must be >= {ge}", v)
    return int(v)


def check_float(cfg: Mapping, key: str, prefix: str = "trainer", *, ge: float | None = None,
                gt: float | None = None, le: float | None = None, none_ok: bool = False) -> float | None:
    v = cfg.get(key)
    name = f"{prefix}.{key}" if prefix else key
    if v is None and none_ok:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(name, "must be a finite number", v)
    v = float(v)
    if ge is not None and v < ge:
        _fail(name, f"must be >= {ge}", v)
    if gt is not None and v <= gt:
        _fail(name, f"must be > {gt}", v)
    if le is not None and v > le:
        _fail(name, f"must be <= {le}", v)
    return v


def check_choice(cfg: Mapping, key: str, choices: Iterable[str], prefix: str = "trainer") -> str:
    v = cfg.get(key)
    choices = tuple(choices)
    if v not in choices:
        _fail(f"{prefix}.{key}" if prefix else key, f"must be one of {list(choices)}", v)
    return v


def check_floats(cfg: Mapping, key: str, n: int | None, prefix: str = "trainer") -> list[float]:
    v = cfg.get(key)
    name = f"{prefix}.{key}" if prefix else key
    if not isinstance(v, Sequence) or isinstance(v, str):
        _fail(name, "must be a list of numbers", v)
    if n is not None and len(v) != n:
        _fail(name, f"must have {n} entries", list(v))
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            _fail(name, "must hold finite numbers only", list(v))
        out.append(float(x))
    return out


def check_keys(cfg: Mapping, allowed: Iterable[str], prefix: str = "trainer") -> None:
    """Reject unknown keys (typos) by name."""
    unknown = sorted(set(cfg) - set(allowed))
    if unknown:
        raise ConfigError(f"{prefix}.{unknown[0]}: unknown setting (known: {sorted(allowed)})")


def split_config(cfg: Any, trainer_keys: Iterable[str], name: str) -> tuple[dict, dict]:
    """Plain ``(run settings, trainer settings)`` of a full training config.

    ``cfg`` is a ``DictConfig`` or mapping with the top-level keys of :data:`RUN_DEFAULTS`
    and a ``trainer`` section; missing run keys take their defaults.
    """
    cfg = to_plain(cfg, "config")
    if not isinstance(cfg, dict) or not isinstance(cfg.get("trainer"), dict):
        raise ConfigError("trainer: the config needs a 'trainer' section")
    run = {**RUN_DEFAULTS, **{k: v for k, v in cfg.items() if k != "trainer"}}
    check_keys({k: v for k, v in run.items()}, list(RUN_DEFAULTS), prefix="")
    check_int(run, "seed", prefix="", ge=0)
    if not isinstance(run["run_dir"], str) or not run["run_dir"]:
        _fail("run_dir", "must be a folder path", run["run_dir"])
    for key in ("resume", "overwrite", "progress", "compile"):
        if not isinstance(run[key], bool):
            _fail(key, "must be true or false", run[key])
    check_choice(run, "logger", LOGGER_TYPES, prefix="")
    if not isinstance(run["ray"], dict) or set(run["ray"]) - {"address"}:
        _fail("ray", "must be a section with one key, address", run["ray"])
    try:
        check_ray_address(run["ray"].get("address"))
    except ValueError as e:
        raise ConfigError(str(e)) from None
    run["ray"] = {"address": run["ray"].get("address")}
    trainer = dict(cfg["trainer"])
    if trainer.get("name") != name:
        _fail("trainer.name", f"must be {name!r} for this trainer", trainer.get("name"))
    check_keys(trainer, trainer_keys)
    return run, trainer


def prepare_run_dir(run: Mapping) -> tuple[Path, Path | None]:
    """``(run_dir, checkpoint to resume or None)``; refuses to clobber a finished or running
    run unless ``resume`` or ``overwrite`` is set."""
    run_dir = Path(run["run_dir"])
    ck = run_dir / CHECKPOINT_NAME
    if run["resume"]:
        if not ck.is_file():
            raise ConfigError(f"resume: true but there is no checkpoint at {ck}")
        return run_dir, ck
    if ck.exists() and not run["overwrite"]:
        raise ConfigError(f"run_dir: {run_dir} already holds a checkpoint; pass resume=true to "
                          f"continue it or overwrite=true to start over")
    return run_dir, None


def check_resume_config(saved: Mapping, current: Mapping, mutable: Iterable[str]) -> None:
    """A resumed run must use the saved trainer settings except the ``mutable`` ones
    (e.g. the iteration budget)."""
    mutable = set(mutable)
    keys = sorted((set(saved) | set(current)) - mutable)
    for k in keys:
        if saved.get(k) != current.get(k):
            raise ConfigError(f"trainer.{k}: resumed run was started with {saved.get(k)!r}, "
                              f"got {current.get(k)!r} (only {sorted(mutable)} may change on resume)")


def open_run(cfg: Any, trainer_keys: Iterable[str], kind: str, mutable: Iterable[str]):
    """Common start of a trainer: ``(run, trainer, seed, run_dir, checkpoint or None)``.

    On resume the checkpoint must be of ``kind``, its trainer settings may differ only in
    ``mutable`` keys, and its seed must equal the run's.
    """
    run, trainer = split_config(cfg, trainer_keys, kind)
    seed = int(run["seed"])
    run_dir, resume_from = prepare_run_dir(run)
    ck = None
    if resume_from is not None:
        ck = load_checkpoint(resume_from, kind=kind)
        check_resume_config(ck["config"]["trainer"], trainer, mutable)
        if ck["config"]["seed"] != seed:
            raise ConfigError(f"seed: resumed run was started with {ck['config']['seed']}, got {seed}")
        ck["resumed_from"] = str(resume_from)
    return run, trainer, seed, run_dir, ck


def episode_seed(seed: int, index: int, batch: int, stream: int = 0) -> int:
    """Env seed of iteration/update ``index`` of a run: robot ``i`` gets ``episode_seed + i``
    (``BipedEnv`` convention). A function of ``(seed, stream, index)`` only (resume-exact),
    distinct per run seed and per ``stream`` (e.g. training vs. evaluation episodes), and
    below ``2**32 - batch`` (NumPy's RandomState range)."""
    entropy = [int(seed), int(stream), int(index)]
    state = np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint32)[0]
    return int(state) % (2**32 - int(batch))


def resolve_preset(name: str, key: str = "trainer.base_controller") -> str | Path:
    """A preset name (``b4lc_torch/presets/<name>.yaml``) or a YAML path, checked to exist."""
    try:
        preset_path(name)
    except (ValueError, FileNotFoundError) as e:
        raise ConfigError(f"{key}: {e}") from None
    return Path(name) if Path(name).suffix in PRESET_SUFFIXES else name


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
