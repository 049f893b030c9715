"""The README as printed: its Python API snippet runs, and every command it prints uses the
project's environment (``.venv/bin/python``, its Ray CLI ``.venv/bin/ray``) or is one of the two
``make`` entry points."""
import re
import shlex
import subprocess
import sys
from pathlib import Path

from hydra import compose, initialize_config_dir

import b4lc_torch.trainers  # noqa: F401 - registers the trainer schemas that configs/trainer/ extend

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.S | re.M)


def test_python_api_snippet_runs(tmp_path):
    (snippet,) = blocks("python")
    proc = subprocess.run([sys.executable, "-c", snippet], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)  # outside the repository: paths come from the package
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "hand_tuned" in proc.stdout


def test_commands_use_the_venv():
    commands = [l for b in blocks("bash") for l in b.splitlines() if l.strip()]
    commands += [c for c in re.findall(r"`([^`\n]+)`", README) if re.search(r"\bpython\b|scripts/\S+\.py ", c)]
    assert commands
    for c in commands:
        assert c == ".venv/bin/python" or c.startswith((".venv/bin/python ", ".venv/bin/ray ", "make ")), c
    assert "source .venv/bin/activate" in README


def quick_start() -> list[list[str]]:
    block = next(b for b in blocks("bash") if "scripts/evaluate.py task=walk episodes=10" in b)
    return [shlex.split(l.split("#")[0]) for l in block.splitlines() if l.strip()]


def hydra_outputs(script: str, overrides: list[str]) -> list[str]:
    """The paths a Hydra script of the quick start writes: its run folder and output settings."""
    name = {"evaluate.py": "evaluate", "figures.py": "figures", "render.py": "render", "train.py": "train"}[script]
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base=None):
        cfg = compose(name, overrides=overrides, return_hydra_config=True)
    paths = [cfg.hydra.run.dir]
    paths += [str(cfg[k]) for k in ("output", "out_dir", "run_dir") if cfg.get(k) is not None]
    return paths


def test_quick_start_writes_only_ignored_files():
    """Every quick-start line writes under outputs/ (ignored by git): its git status stays clean."""
    written = []
    for argv in quick_start():
        script, args = Path(argv[1]).name, [a for a in argv[2:] if not a.startswith("-")]
        if script in ("evaluate.py", "figures.py", "render.py", "train.py"):
            written += hydra_outputs(script, args)
        elif script == "plot.py":
            written += args  # figures go into the run folder
        elif script == "tune_reflexes.py":
            written.append("outputs/tune_reflexes/best.yaml")  # its --output default
            assert "--output" not in argv
        else:
            assert script == "benchmark.py" and "--output" not in argv, argv
    assert len(written) >= 10
    for path in written:
        assert path.startswith("outputs/"), path
        ignored = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT)
        assert ignored.returncode == 0, f"{path} is not ignored by git"
