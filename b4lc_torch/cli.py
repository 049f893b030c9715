"""Command-line helpers shared by the Hydra entry scripts."""
from __future__ import annotations

from hydra.utils import to_absolute_path

# configs/controller/ is a Hydra config group, so Hydra rejects a plain ``controller=X`` override
# ("No match in the defaults list"); scripts rename it to this key before Hydra parses argv.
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
    """A preset name as is; a YAML path made absolute relative to the launch directory."""
    name = str(name)
    return to_absolute_path(name) if name.endswith((".yaml", ".yml")) else name


def cfv_argument(cfg, default: str | None = None) -> str | None:
    """The CFV slot choice: ``checkpoint=<.pt>``, else ``cfv=pi|off|<.pt>``, else ``default``
    (``None``: the preset's ``cfv.kind``). Checkpoint paths are made absolute."""
    choice = cfg.get("checkpoint") or cfg.get("cfv") or default
    if choice is None:
        return None
    choice = str(choice)
    return to_absolute_path(choice) if choice.endswith(".pt") else choice
