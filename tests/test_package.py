"""The built wheel ships the controller presets: every preset loads from a process started outside
the checkout, with only the installed wheel and the venv's site-packages on ``sys.path``."""
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# -S: no .pth files, so the venv's editable install (which points at the checkout) stays out.
LOAD_ALL = """
import sys
sys.path[:0] = [{site!r}]
sys.path.append({venv!r})
import b4lc_torch
from b4lc_torch.control.presets import PRESET_DIR, load_controller, preset_names
assert b4lc_torch.__file__.startswith({site!r}), b4lc_torch.__file__
assert str(PRESET_DIR).startswith({site!r}), PRESET_DIR
for name in preset_names():
    load_controller(name)
print(" ".join(preset_names()))
"""


def test_wheel_ships_every_preset(tmp_path):
    # Build from a copy: an in-tree build would leave build/ and egg-info in the checkout.
    src = tmp_path / "src"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("b4lc_torch", "suites"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    wheel = subprocess.run(pip + ["wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
                                  "-w", str(tmp_path / "wheel"), str(src)],
                           capture_output=True, text=True, timeout=120)
    assert wheel.returncode == 0, wheel.stderr
    (built,) = (tmp_path / "wheel").glob("b4lc_torch-*.whl")
    site = tmp_path / "site"
    install = subprocess.run(pip + ["install", "--no-deps", "--no-index", "-q", "--target", str(site),
                                    str(built)], capture_output=True, text=True, timeout=120)
    assert install.returncode == 0, install.stderr

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = LOAD_ALL.format(site=str(site), venv=sysconfig.get_paths()["purelib"])
    proc = subprocess.run([sys.executable, "-S", "-c", code], cwd=elsewhere,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    shipped = sorted(p.stem for p in (ROOT / "b4lc_torch" / "presets").glob("*.yaml"))
    assert proc.stdout.split() == shipped
    assert "hand_tuned" in shipped
