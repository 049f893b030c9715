"""``b4lc_torch.cli``: a failed Hydra run leaves no run folder behind; a mistyped setting is one line."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

TASK = f"""
import sys
sys.path.insert(0, {str(ROOT)!r})
import hydra
from b4lc_torch.cli import remove_run_dir_on_error

@hydra.main(config_path=None, version_base=None)
@remove_run_dir_on_error
def main(cfg):
    if cfg.fail == "exit":
        sys.exit(2)
    if cfg.fail == "raise":
        raise RuntimeError("boom")

main()
"""


def run_task(tmp_path, run_dir, fail):
    script = tmp_path / "task.py"
    script.write_text(TASK)
    return subprocess.run([sys.executable, str(script), f"hydra.run.dir={run_dir}", f"+fail={fail}"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)


def test_failed_run_leaves_no_run_dir(tmp_path):
    assert run_task(tmp_path, tmp_path / "ok", "none").returncode == 0
    assert (tmp_path / "ok" / ".hydra" / "config.yaml").is_file()  # a successful run keeps its record
    assert run_task(tmp_path, tmp_path / "exit", "exit").returncode == 2
    assert run_task(tmp_path, tmp_path / "raise", "raise").returncode != 0
    assert not (tmp_path / "exit").exists() and not (tmp_path / "raise").exists()
    assert run_task(tmp_path, "runs/a/b", "exit").returncode == 2  # relative: its new parents go too
    assert (tmp_path / "ok").is_dir() and not (tmp_path / "runs").exists()


def test_failed_run_in_a_reused_folder_keeps_other_files(tmp_path):
    kept = tmp_path / "reused" / "result.json"
    kept.parent.mkdir()
    kept.write_text("{}")
    assert run_task(tmp_path, kept.parent, "exit").returncode == 2
    assert sorted(p.name for p in kept.parent.iterdir()) == ["result.json"]


def test_failed_evaluate_leaves_no_outputs_folder(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), "controller=no_such_preset",
                           "episodes=1", "compile=false"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "no_such_preset" in proc.stderr
    assert not (tmp_path / "outputs").exists()  # neither outputs/evaluate/<time>/ nor its parents


@pytest.mark.parametrize("script, args, message", [
    ("train.py", ["trainer.iteratons=5"], "error: trainer.iteratons: no such setting; did you mean trainer.iterations?"),
    ("train.py", ["trainer=nosuch"], "error: trainer: no choice 'nosuch' (known: emrl, ppo, pso)"),
    ("train.py", ["experiment=emrl_rough9"], "error: experiment: no choice 'emrl_rough9' (known: "),
    ("evaluate.py", ["episode=3"], "error: episode: no such setting; did you mean episodes?"),
])
def test_a_mistyped_setting_is_one_line_naming_it(tmp_path, script, args, message):
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / script), *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stdout == "", res.stdout + res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith(message), res.stderr
    assert not (tmp_path / "outputs").exists()
