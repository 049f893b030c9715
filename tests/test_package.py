"""The built wheel: it ships every controller preset (loaded from a process started outside the
checkout, with only the installed wheel and the venv's site-packages on ``sys.path``), and the
venv the tests run in satisfies its dependency ranges."""
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]

# Run with -S: no .pth files, so the venv's editable install (which points at the checkout) stays out.
LOAD_ALL = """
import sys
sys.path[:0] = [{site!r}]
sys.path.append({venv!r})
import b4lc_torch
from b4lc_torch.control import load_controller
from b4lc_torch.control.presets import PRESET_DIR, preset_names
assert b4lc_torch.__file__.startswith({site!r}), b4lc_torch.__file__
assert str(PRESET_DIR).startswith({site!r}), PRESET_DIR
for name in preset_names():
    load_controller(name)
print(" ".join(preset_names()))
"""


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    # Build from a copy: an in-tree build would leave build/ and egg-info in the checkout.
    src = tmp / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("b4lc_torch", "suites"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    proc = subprocess.run(PIP + ["wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
                                 "-w", str(tmp / "dist"), str(src)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    (built,) = (tmp / "dist").glob("b4lc_torch-*.whl")
    return built


def test_wheel_ships_every_preset(wheel, tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(PIP + ["install", "--no-deps", "--no-index", "-q", "--target", str(site),
                                 str(wheel)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = LOAD_ALL.format(site=str(site), venv=sysconfig.get_paths()["purelib"])
    proc = subprocess.run([sys.executable, "-S", "-c", code], cwd=elsewhere,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    shipped = sorted(p.stem for p in (ROOT / "b4lc_torch" / "presets").glob("*.yaml"))
    assert "hand_tuned" in shipped
    assert proc.stdout.split() == shipped


def test_venv_satisfies_the_dependency_ranges(wheel):
    with zipfile.ZipFile(wheel) as z:
        (name,) = [n for n in z.namelist() if n.endswith(".dist-info/METADATA")]
        lines = z.read(name).decode().splitlines()
    requirements = [Requirement(l.split(":", 1)[1]) for l in lines if l.startswith("Requires-Dist:")]
    assert {"torch", "torchrl", "tensordict", "mujoco", "dm-control"} <= {r.name for r in requirements}
    for r in requirements:
        installed = metadata.version(r.name)
        assert r.specifier.contains(installed, prereleases=True), f"{r.name} {installed} not in {r.specifier}"
        assert any(s.operator == "<" for s in r.specifier), f"{r.name}: no upper bound"
