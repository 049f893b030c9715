"""Command-line helpers shared by the Hydra entry scripts."""
from __future__ import annotations

import difflib
import functools
import sys
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.utils import get_original_cwd, to_absolute_path

from b4lc_torch.control.presets import preset_reference

# The preset named on the command line goes to its own key, so ``controller=X``, ``+controller=X``
# and ``++controller=X`` all work (Hydra refuses ``+`` on a key the config already has).
CLI_KEY = "cli_controller"


#: The config keys of each task's ground (``suites.biped`` task kwargs of the same names).
GROUND_KEYS = {"rough": ("max_height", "density"), "slope": ("slope_deg",), "steps": ("step_height", "stairs")}


def ground_kwargs(cfg) -> dict:
    """The task kwargs of ``cfg.task``'s ground that ``cfg`` sets (keys it lacks or sets to null
    are left to the task's defaults)."""
    keys = GROUND_KEYS.get(cfg.task, ())
    return {k: cfg[k] for k in keys if cfg.get(k) is not None}


def route_controller_override(argv: list[str]) -> list[str]:
    """``controller=X`` (also ``+``/``++``) -> ``++cli_controller=X``; other arguments unchanged."""
    out = []
    for a in argv:
        key, eq, value = a.partition("=")
        out.append(f"++{CLI_KEY}={value}" if eq and key.lstrip("+") == "controller" else a)
    return out


def remove_run_dir_on_error(task):
    """Wrap a Hydra task function (under ``@hydra.main``) so that a run that fails, by an
    exception or a non-zero ``sys.exit``, leaves no run folder (``hydra.run.dir``) behind."""
    @functools.wraps(task)  # Hydra unwraps it to find the script's config_path
    def wrapped(cfg):
        try:
            return task(cfg)
        except SystemExit as e:
            if e.code not in (None, 0):
                _remove_run_dir()
            raise
        except BaseException:
            _remove_run_dir()
            raise
    return wrapped


def _remove_run_dir() -> None:
    """Remove what Hydra wrote for this run (the ``.hydra/`` record and the job log), then each
    folder that this emptied, up to the launch directory (``outputs/evaluate/<time>``, then
    ``outputs/evaluate``, ...): a reused folder keeps anything else in it."""
    hydra = HydraConfig.get()
    run_dir = Path(hydra.runtime.output_dir)
    record = run_dir / hydra.output_subdir if hydra.output_subdir is not None else run_dir
    written = [record / n for n in ("config.yaml", "hydra.yaml", "overrides.yaml")]
    for f in [run_dir / f"{hydra.job.name}.log", *written]:
        f.unlink(missing_ok=True)
    launch = Path(hydra.runtime.cwd).resolve()
    folders = [record, run_dir]
    if run_dir.resolve().is_relative_to(launch):
        folders += [d for d in run_dir.resolve().parents if d.is_relative_to(launch) and d != launch]
    for d in folders:
        try:
            d.rmdir()
        except FileNotFoundError:  # the record was the run folder itself (hydra.output_subdir=null)
            continue
        except OSError:  # not empty: keep it and its parents
            break


def preset_argument(cfg, key: str = "controller") -> str:
    """The preset of the setting ``key`` (for ``controller`` the one named on the command line):
    :func:`~b4lc_torch.control.presets.preset_reference` against the launch directory."""
    value = (cfg.get(CLI_KEY) if key == "controller" else None) or cfg.get(key)
    return str(preset_reference(value, cwd=get_original_cwd()))


def cfv_argument(cfg, default: str | None = None) -> str | None:
    """The CFV slot choice: ``checkpoint=<.pt>``, else ``cfv=pi|off|<.pt>``, else ``default``
    (``None``: the preset's ``cfv.kind``). Checkpoint paths are made absolute."""
    choice = cfg.get("checkpoint") or cfg.get("cfv") or default
    if choice is None:
        return None
    choice = str(choice)
    return to_absolute_path(choice) if choice.endswith(".pt") else choice


def check_overrides(config_name: str, argv: list[str]) -> None:
    """Stop with a one-line error (exit status 2) for a command-line setting that the config
    ``configs/<config_name>.yaml`` does not have (``trainer.iteratons=5``: the closest name is
    suggested) or a config-group choice that does not exist (``trainer=nosuch``), before Hydra
    composes the run. ``+key=`` / ``++key=`` (deliberate additions) and ``hydra.*`` pass."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    configs = Path(__file__).resolve().parents[1] / "configs"
    pairs = [a.partition("=") for a in argv if "=" in a and not a.startswith(("+", "~", "hydra."))]
    groups = {d.name for d in configs.iterdir() if d.is_dir()}
    choices = [f"{k}={v}" for k, _, v in pairs if k in groups]
    for key, _, value in pairs:  # an optional group (experiment) would take an unknown choice silently
        if key in groups and value not in ("null", "") and not (configs / key / f"{value}.yaml").is_file():
            known = sorted(p.stem for p in (configs / key).glob("*.yaml"))
            _stop(f"{key}: no choice {value!r} (known: {', '.join(known)})")
    with initialize_config_dir(config_dir=str(configs), version_base=None):
        cfg = compose(config_name, overrides=choices)
    missing = object()
    for key, _, _ in pairs:
        if key in groups or key == CLI_KEY or OmegaConf.select(cfg, key, default=missing) is not missing:
            continue
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        known = list(node.keys()) if OmegaConf.is_dict(node) else []
        close = difflib.get_close_matches(leaf, known, n=1)
        hint = f"did you mean {'.'.join(filter(None, (parent, close[0])))}?" if close else \
            f"known: {', '.join(sorted(known))}"
        _stop(f"{key}: no such setting; {hint}")


def _stop(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)
