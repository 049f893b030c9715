"""Controller presets: YAML files shipped in ``b4lc_torch/presets`` (package data) or any path.

The one place that resolves a preset name (:func:`preset_path`), states and checks the schema
of a preset (:data:`PRESET_KEYS`, :data:`OPTIONAL_KEYS`, :func:`check_preset`), loads it
(:func:`load_config`) and writes a variant of it (:func:`write_preset`).
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import yaml

PRESET_DIR = Path(__file__).resolve().parents[1] / "presets"
PRESET_SUFFIXES = (".yaml", ".yml")
#: The keys of a preset, per section: required, and optional ones (``None`` switches them off).
PRESET_KEYS = {
    None: ("control_timestep", "v_ref", "contact_force", "modes", "phases", "motor_patterns", "posture",
           "foot_placement", "knee", "ankle", "cfv", "xcom", "holds"),
    "modes": ("standing_time", "shift_time", "first_swing_leg"),
    "phases": ("propel_angle", "max_propulsion", "min_swing", "lock_margin", "landing_offset", "max_swing"),
    "motor_patterns": ("params", "lp_duration", "ahs_duration", "lp_max_torque", "ahs_max_torque"),
    "posture": ("pitch_ref", "kp_pitch", "kd_pitch", "kp_roll", "kd_roll", "kp_yaw", "kd_yaw"),
    "foot_placement": ("theta0", "start_theta0", "ramp_time", "c_d", "c_v", "kp", "kd", "clearance_angle",
                       "kp_swing", "kd_swing", "lat_offset", "lat_c_v", "kp_lat", "kd_lat", "kp_yaw", "kd_yaw"),
    "knee": ("acceptance_angle", "stance_angle", "kp_stance", "kd_stance", "propel_angle", "kp_propel",
             "swing_angle", "kp_swing", "kd_swing", "extend_after", "extend_ramp", "landing_angle",
             "kp_extend", "kd_extend"),
    "ankle": ("swing_foot_pitch", "kp_swing", "kd_swing", "kp_stance", "kd_stance", "kp_roll", "kd_roll",
              "standing_gain", "lateral_gain", "standing_offset", "initiation_lean", "weight_shift",
              "initiation_torque"),
    "cfv": ("kind", "kp", "ki", "max_torque", "update_period"),
    "xcom": ("step_duration",),
    "holds": ("posture", "kp_abdomen", "kd_abdomen", "kp_arm", "kd_arm"),
}
OPTIONAL_KEYS = {"phases": ("min_double_support",), "knee": ("c_ground",),
                 "foot_placement": ("retraction", "max_angle"),
                 "ankle": ("stance_angle", "propel_angle", "kp_propel"), "cfv": ("max_brake",)}


def check_preset(config: dict) -> None:
    """Raise ``ValueError`` naming the first missing or unknown key of a preset (e.g. a typo)."""
    if not isinstance(config, dict):
        raise ValueError(f"controller preset: expected a mapping, got {type(config).__name__}")
    for section, keys in PRESET_KEYS.items():
        values = config if section is None else config.get(section)
        where = "" if section is None else f"{section}."
        if not isinstance(values, dict):
            raise ValueError(f"controller preset: section {section!r} must be a mapping")
        allowed = set(keys) | set(OPTIONAL_KEYS.get(section, ()))
        for k in keys:
            if k not in values:
                raise ValueError(f"controller preset: missing key {where}{k}")
        for k in values:
            if k not in allowed:
                raise ValueError(f"controller preset: unknown key {where}{k} (known: {', '.join(sorted(allowed))})")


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


def preset_reference(preset: str | Path, cwd: str | Path | None = None) -> str | Path:
    """How runs, loaders and records name a preset: a shipped preset's name as is, a YAML path
    made absolute against ``cwd`` (default: the current directory). Nothing is read or checked."""
    path = Path(preset)
    if path.suffix not in PRESET_SUFFIXES:
        return str(preset)
    return path if path.is_absolute() else Path(cwd or Path.cwd()) / path


def load_config(preset: str | Path) -> dict:
    """The parameter dict of a preset name (``"hand_tuned"``) or a YAML file path."""
    path = preset_path(preset)
    with open(path) as f:
        config = yaml.safe_load(f)
    if not isinstance(config, dict) or "motor_patterns" not in config:
        raise ValueError(f"{path} is not a B4LC controller preset (no 'motor_patterns' section)")
    return config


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
