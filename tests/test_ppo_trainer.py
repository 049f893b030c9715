"""Tests of ``trainer=ppo`` (b4lc_torch.trainers.ppo): outputs, checkpoint, exact resume after
SIGKILL, the learned CFV in evaluation, config checks. Budgets are tiny (2 robots, 2 walking steps per episode)."""
from __future__ import annotations

import csv
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from b4lc_torch.control.reflexes.cfv import load_cfv_checkpoint
from b4lc_torch.evaluation import run_episodes
from b4lc_torch.trainers import ConfigError, make_trainer

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
PPO_TINY = ["trainer=ppo", "trainer.frames_per_batch=48", "trainer.num_envs=2", "trainer.epochs=1",
            "trainer.minibatch=32", "trainer.steps=2", "trainer.time_limit=4", "trainer.eval_every=1",
            "trainer.eval_episodes=1", "trainer.base_controller=hand_tuned", "compile=false"]


def make_cfg(run_dir: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):
        return compose("train", overrides=[f"run_dir={run_dir}", "progress=false", "logger=csv", *overrides])


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def checkpoint_iteration(path: Path) -> int:
    try:
        return torch.load(path, weights_only=True)["iteration"]
    except (FileNotFoundError, EOFError, RuntimeError):  # not written yet
        return -1


def killed_after_first_batch(run_dir: Path) -> None:
    """``train.py`` of 2 batches, killed with SIGKILL once batch 0's checkpoint is on disk
    (collecting batch 1, mid-episode: each robot's episode runs on over the batch boundary)."""
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), *PPO_TINY, "trainer.frames=96",
           f"run_dir={run_dir}", "progress=false", "logger=csv"]
    proc = subprocess.Popen(cmd, cwd=run_dir.parent, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while checkpoint_iteration(run_dir / "checkpoint.pt") < 1 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, f"the run ended before it was killed: {proc.stderr.read().decode()[-2000:]}"
    proc.kill()
    proc.wait(timeout=60)
    assert checkpoint_iteration(run_dir / "checkpoint.pt") == 1


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """An uninterrupted 2-batch run, and the same run killed between its two checkpoints and
    resumed."""
    root = tmp_path_factory.mktemp("ppo")
    make_trainer(make_cfg(root / "uninterrupted", *PPO_TINY, "trainer.frames=96")).train()
    run_dir = root / "run"
    killed_after_first_batch(run_dir)
    resumed = make_trainer(make_cfg(run_dir, *PPO_TINY, "trainer.frames=96", "resume=true"))
    assert resumed.batches_done == 1 and resumed.frames_done == 48
    summary = resumed.train()
    return run_dir, resumed, summary


@pytest.mark.parametrize("table", ["ppo_episodes", "ppo_batches", "ppo_eval"])
def test_ppo_killed_and_resumed_writes_the_rows_of_the_uninterrupted_run(ppo_run, table):
    run_dir, _, _ = ppo_run
    wall_clock = {"seconds"}
    resumed, uninterrupted = ([{k: v for k, v in r.items() if k not in wall_clock} for r in read_rows(d / f"{table}.csv")]
                              for d in (run_dir, run_dir.parent / "uninterrupted"))
    assert resumed and resumed == uninterrupted


def test_ppo_run_writes_outputs_and_resumes(ppo_run):
    run_dir, trainer, summary = ppo_run
    batches = read_rows(run_dir / "ppo_batches.csv")
    assert [int(r["update"]) for r in batches] == [0, 1]
    assert [int(r["frames"]) for r in batches] == [48, 96]
    assert all(1.0 <= float(r["sigma"]) <= 15.0 for r in batches)
    assert [int(r["update"]) for r in read_rows(run_dir / "ppo_eval.csv")] == [-1, 0, 1]  # the initial CFV first
    episodes = read_rows(run_dir / "ppo_episodes.csv")
    assert episodes and all(float(r["return"]) > 0 and int(float(r["decisions"])) > 0 for r in episodes)
    assert int(batches[-1]["episodes"]) == len(episodes)
    assert (run_dir / "fig7_ppo.png").read_bytes()[:4] == b"\x89PNG"
    assert summary["checkpoint"] == run_dir / "checkpoint.pt"


def test_ppo_checkpoint_loads_weights_only_and_in_evaluation(ppo_run):
    run_dir, trainer, _ = ppo_run
    ck = torch.load(run_dir / "checkpoint.pt", weights_only=True)
    assert ck["kind"] == "ppo" and ck["iteration"] == 2 and ck["frames"] == 96
    slot = load_cfv_checkpoint(run_dir / "checkpoint.pt")
    assert torch.equal(slot.net.theta.detach(), trainer.net.theta.detach())
    state = torch.rand(4, 2, 3)
    torch.testing.assert_close(slot(state, torch.zeros(4, 1), torch.zeros(4, 1)), trainer.net(state))
    rollout = run_episodes("hand_tuned", "rough", episodes=1, cfv=str(run_dir / "checkpoint.pt"), time_limit=0.1)
    assert rollout.batch_size[0] == 1  # what scripts/evaluate.py checkpoint= runs


def test_ppo_resume_refuses_changed_settings(ppo_run):
    run_dir, _, _ = ppo_run
    with pytest.raises(ConfigError, match="trainer.actor_lr"):
        make_trainer(make_cfg(run_dir, *PPO_TINY, "trainer.actor_lr=0.5", "resume=true"))


@pytest.mark.parametrize("overrides,key", [
    (["trainer=ppo", "trainer.frames_per_batch=10", "trainer.num_envs=4"], r"trainer\.frames_per_batch"),
    (["trainer=ppo", "trainer.sigma_init=20"], r"trainer\.sigma_init"),
    (["trainer=ppo", "trainer.gamma=1.5"], r"trainer\.gamma"),
    (["trainer=ppo", "trainer.critic_cells=[0]"], r"trainer\.critic_cells"),
    (["trainer=ppo", "trainer.max_torque=null"], r"trainer\.max_torque"),
])
def test_bad_ppo_config_fails_before_simulating(tmp_path, overrides, key):
    with pytest.raises(ConfigError, match=key):
        make_trainer(make_cfg(tmp_path / "run", *overrides))
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_unknown_ppo_key_fails_at_compose_and_in_make_trainer(tmp_path):
    with pytest.raises(Exception, match="bogus"):
        make_cfg(tmp_path / "run", "trainer=ppo", "trainer.bogus=1")
    with pytest.raises(ConfigError, match=r"^trainer\.bogus: "):  # forced in with +: the trainer refuses it
        make_trainer(make_cfg(tmp_path / "run", "trainer=ppo", "+trainer.bogus=1"))
    with pytest.raises(ConfigError, match=r"^trainer\.bogus: "):
        make_trainer({"run_dir": str(tmp_path / "run"), "trainer": {"name": "ppo", "bogus": 1}})
