"""Command-line helpers shared by the Hydra entry scripts."""
from __future__ import annotations

from pathlib import Path

from hydra.utils import to_absolute_path

from b4lc_torch.control.presets import PRESET_SUFFIXES

# The preset named on the command line goes to its own key, so ``controller=X``, ``+controller=X``
# and ``++controller=X`` all work (Hydra refuses ``+`` on a key the config already has).
CLI_KEY = "cli_controller"


def route_controller_override(argv: list[str]) -> list[str]:
    """``controller=X`` (also ``+``/``++``) -> ``++cli_controller=X``; other arguments unchanged."""
    out = []
    for a in argv:
        key, eq, value = a.partition("=")
        out.append(f"++{CLI_KEY}={value}" if eq and key.lstrip("+") == "controller" else a)
    return out


def preset_argument(cfg) -> str:
    """The controller preset named on the command line (or in the config): a preset name, or a
    YAML path made absolute relative to the launch directory."""
    return preset_path(cfg.get(CLI_KEY) or cfg.controller)


def preset_path(name) -> str:
    """A preset name as is; a YAML path made absolute relative to the launch directory. Both are
    resolved by :func:`b4lc_torch.control.presets.preset_path` when loaded."""
    name = str(name)
    return to_absolute_path(name) if Path(name).suffix in PRESET_SUFFIXES else name


def cfv_argument(cfg, default: str | None = None) -> str | None:
    """The CFV slot choice: ``checkpoint=<.pt>``, else ``cfv=pi|off|<.pt>``, else ``default``
    (``None``: the preset's ``cfv.kind``). Checkpoint paths are made absolute."""
    choice = cfg.get("checkpoint") or cfg.get("cfv") or default
    if choice is None:
        return None
    choice = str(choice)
    return to_absolute_path(choice) if choice.endswith(".pt") else choice
