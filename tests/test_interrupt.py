"""Ctrl-C (SIGINT) in a training run: one line that says how to continue, a non-zero exit, and
``resume=true`` continues to the result of an uninterrupted run, also from before the first step."""
import csv
import signal
import subprocess
import sys
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from b4lc_torch.trainers import make_trainer

ROOT = Path(__file__).resolve().parents[1]
QUIET = ["progress=false", "logger=none", "compile=false"]
PSO = ["trainer=pso", "trainer.n_particles=2", "trainer.iterations=2", "trainer.time_limit=1.5",
       "trainer.base_controller=hand_tuned", "trainer.workers=1"]
EMRL = ["trainer=emrl", "trainer.K=2", "trainer.episodes=4", "trainer.time_limit=1.5", "trainer.eval_every=0",
        "trainer.num_best=3", "trainer.base_controller=hand_tuned", "trainer.workers=1"]


def train_here(args, run_dir) -> None:
    """The uninterrupted reference run, in this process (no interpreter start-up)."""
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base=None):
        cfg = compose("train", overrides=[*args, *QUIET, f"run_dir={run_dir}"])
    make_trainer(cfg).train()


def train(args, run_dir, *extra):
    return [sys.executable, str(ROOT / "scripts" / "train.py"), *args, *QUIET, f"run_dir={run_dir}", *extra]


def rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path) as f:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]


def interrupt(cmd, ready, cwd) -> tuple[int, str]:
    """Run ``cmd``, send SIGINT once ``ready()`` holds (polled), return its exit status and stderr."""
    # SIGINT as at a terminal, also where this process ignores it (a pytest-xdist worker): an
    # ignored SIGINT is inherited, and Python installs no KeyboardInterrupt handler then.
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 180
    while not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    return proc.returncode, err


def check_interrupted(code: int, err: str, step: str) -> None:
    lines = [l for l in err.splitlines() if "interrupted" in l]
    assert code == 130 and "Traceback" not in err, err[-3000:]
    assert len(lines) == 1 and f"interrupted at {step}" in lines[0] and "continue with:" in lines[0], err
    assert lines[0].rstrip().endswith("resume=true")


def resume(cmd, cwd):
    res = subprocess.run([*cmd, "resume=true"], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]


def test_pso_interrupted_before_and_during_an_iteration_resumes_to_the_same_run(tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    train_here(PSO, ref)
    cmd = train(PSO, run)
    code, err = interrupt(cmd, lambda: (run / "checkpoint.pt").is_file(), tmp_path)  # before the first
    check_interrupted(code, err, "iteration 0 of 2")
    code, err = interrupt([*cmd, "resume=true"], lambda: len(rows(run / "pso.csv")) >= 1, tmp_path)
    check_interrupted(code, err, "iteration 1 of 2")
    resume(cmd, tmp_path)
    assert rows(run / "pso.csv") == rows(ref / "pso.csv") and len(rows(ref / "pso.csv")) == 2


def test_emrl_interrupted_during_an_update_resumes_to_the_same_run(tmp_path):
    ref, run = tmp_path / "ref", tmp_path / "run"
    train_here(EMRL, ref)
    cmd = train(EMRL, run)
    code, err = interrupt(cmd, lambda: len(rows(run / "emrl_episodes.csv")) >= 2, tmp_path)
    check_interrupted(code, err, "update 1 of 2")
    resume(cmd, tmp_path)
    assert rows(run / "emrl_episodes.csv") == rows(ref / "emrl_episodes.csv")
    assert len(rows(ref / "emrl_episodes.csv")) == 4
