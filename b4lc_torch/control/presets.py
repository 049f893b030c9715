"""Controller presets: YAML files shipped in ``b4lc_torch/presets`` (package data) or any path,
loaded into B4LC."""
from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

from b4lc_torch.control.controller import B4LC
from b4lc_torch.checkpoints import load_cfv_checkpoint
from b4lc_torch.control.reflexes import PICFV

PRESET_DIR = Path(__file__).resolve().parents[1] / "presets"
PRESET_SUFFIXES = (".yaml", ".yml")


def preset_names() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def preset_path(preset: str | Path) -> Path:
    """The YAML file of a preset name (``"hand_tuned"``) or path: the one resolver of preset names."""
    path = Path(preset)
    if path.suffix not in PRESET_SUFFIXES:
        path = PRESET_DIR / f"{preset}.yaml"
        if not path.is_file():
            raise ValueError(f"unknown controller preset {str(preset)!r}; "
                             f"available: {preset_names()} or a path to a .yaml file")
    if not path.is_file():
        raise FileNotFoundError(f"controller preset file not found: {path}")
    return path


def load_config(preset: str | Path) -> dict:
    """The parameter dict of a preset name (``"hand_tuned"``) or a YAML file path."""
    path = preset_path(preset)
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


#: The motor patterns that :func:`ablate` can switch off: the index of their amplitude in
#: ``motor_patterns.params`` (A_a of Leg Propel, A_h of Active Hip Swing).
ABLATIONS = {"leg_propel": 2, "active_hip_swing": 5}


def ablate(config: dict, units) -> dict:
    """A copy of ``config`` with the motor patterns ``units`` (names of :data:`ABLATIONS`) off
    (amplitude 0), for ablation studies of what carries the gait."""
    config = {**config, "motor_patterns": dict(config["motor_patterns"])}
    params = [float(v) for v in config["motor_patterns"]["params"]]
    for unit in units:
        if unit not in ABLATIONS:
            raise ValueError(f"ablate: unknown motor pattern {unit!r}; expected some of {sorted(ABLATIONS)}")
        params[ABLATIONS[unit]] = 0.0
    config["motor_patterns"]["params"] = params
    return config


def load_controller(preset: str | Path = "hand_tuned", cfv: str | None = None,
                    compile: bool = False, ablate_units=()) -> B4LC:
    """The B4LC policy of a preset name or YAML path; ``cfv`` overrides the preset's CFV kind,
    ``compile`` runs it through ``torch.compile`` (see :class:`B4LC`), ``ablate_units`` switches
    motor patterns off (:func:`ablate`)."""
    config = ablate(load_config(preset), ablate_units)
    return B4LC(config, cfv=make_cfv(config, cfv), compile=compile)


def _format_value(value) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(repr(float(v)) for v in value) + "]"
    return repr(float(value)) if not isinstance(value, str) else repr(value)


def write_preset(base: str | Path | dict, path: str | Path, values: dict | None = None, header: str = "") -> Path:
    """Write a copy of the preset ``base`` (name, path, or a config dict) with ``values``
    (``{"section.name": value}``, e.g. ``{"motor_patterns.params": [...]}``) replaced.

    For a preset file the text (comments included) is kept and only the value of each replaced
    line is rewritten; a dict is dumped with PyYAML. ``header`` lines go first as comments. The
    written file is read back and checked against ``values``; the write is atomic.
    """
    values = dict(values or {})
    if isinstance(base, dict):
        config = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
        for key, value in values.items():
            section, name = key.split(".")
            config[section][name] = value
        out = yaml.safe_dump(config, sort_keys=False, default_flow_style=None)  # lists of numbers inline
        source = ""
    else:
        src = preset_path(base)
        lines = src.read_text().splitlines(keepends=True)
        for key, value in values.items():
            section, name = key.split(".")
            lines = _replace_line(lines, section, name, _format_value(value), src)
        out = "".join(lines)
        source = f"# base preset: {src.name}\n"
    out = "".join(f"# {h}\n" for h in header.splitlines()) + source + out
    check = yaml.safe_load(out)
    for key, value in values.items():
        section, name = key.split(".")
        if yaml.safe_load(_format_value(value)) != check[section][name]:
            raise RuntimeError(f"writing {path}: {key} did not round-trip")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(out)
    os.replace(tmp, path)
    return path


def _replace_line(lines: list[str], section: str, name: str, value: str, src: Path) -> list[str]:
    """``lines`` with the ``name:`` line of top-level ``section:`` set to ``value`` (its comment kept);
    a block list under it (``- item`` lines) is replaced too."""
    inside = False
    for i, line in enumerate(lines):
        if re.match(rf"^{re.escape(section)}:\s*(#.*)?$", line):
            inside = True
            continue
        if inside and re.match(r"^\S", line):
            break
        m = re.match(rf"^(?P<indent>[ \t]+){re.escape(name)}:[ \t]*(?P<value>\[[^\]]*\]|[^#\n]*?)"
                     rf"(?P<rest>[ \t]*#.*)?$", line.rstrip("\n")) if inside else None
        if m:
            new = f"{m['indent']}{name}: {value}"
            if m["rest"]:
                column = len(line.rstrip("\n")) - len(m["rest"].lstrip())  # keep the comment's column
                new += " " * max(1, column - len(new)) + m["rest"].lstrip()
            end = i + 1
            while not m["value"].strip() and end < len(lines) and re.match(r"^[ \t]*- ", lines[end]):
                end += 1
            return list(lines[:i]) + [new + "\n"] + list(lines[end:])
    raise ValueError(f"{src}: no {section}.{name} to replace")
