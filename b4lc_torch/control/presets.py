"""Controller presets: YAML files under ``configs/controller`` (or any path), loaded into B4LC."""
from __future__ import annotations

from pathlib import Path

import yaml

from b4lc_torch.control.controller import B4LC
from b4lc_torch.checkpoints import load_cfv_checkpoint
from b4lc_torch.control.reflexes import PICFV

PRESET_DIR = Path(__file__).resolve().parents[2] / "configs" / "controller"


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def load_config(preset: str | Path) -> dict:
    """The parameter dict of a preset name (``"hand_tuned"``) or a YAML file path."""
    path = Path(preset)
    if path.suffix not in (".yaml", ".yml"):
        path = PRESET_DIR / f"{preset}.yaml"
        if not path.is_file():
            raise ValueError(f"unknown controller preset {str(preset)!r}; "
                             f"available: {preset_names()} or a path to a .yaml file")
    if not path.is_file():
        raise FileNotFoundError(f"controller preset file not found: {path}")
    with open(path) as f:
        config = yaml.safe_load(f)
    if not isinstance(config, dict) or "motor_patterns" not in config:
        raise ValueError(f"{path} is not a B4LC controller preset (no 'motor_patterns' section)")
    return config


def make_cfv(config: dict, kind: str | None = None):
    """The CFV slot module: ``"pi"`` (baseline), ``"off"``, or a learned CFV checkpoint path (.pt)."""
    kind = config["cfv"]["kind"] if kind is None else kind
    kind = "off" if kind is False else str(kind)  # YAML 1.1 reads an unquoted off as false
    if kind == "off":
        return None
    if kind == "pi":
        c = config["cfv"]
        return PICFV(c["kp"], c["ki"], c["max_torque"])
    if kind.endswith(".pt"):
        return load_cfv_checkpoint(kind)
    raise ValueError(f"cfv {kind!r}: expected 'pi', 'off' or the path of a learned CFV checkpoint (.pt)")


def load_controller(preset: str | Path = "hand_tuned", cfv: str | None = None,
                    compile: bool = False) -> B4LC:
    """The B4LC policy of a preset name or YAML path; ``cfv`` overrides the preset's CFV kind,
    ``compile`` runs it through ``torch.compile`` (see :class:`B4LC`)."""
    config = load_config(preset)
    return B4LC(config, cfv=make_cfv(config, cfv), compile=compile)
