"""Tests of the PSO and EM-RL trainers, their checkpoints, config checks, plots and CLI.

Episodes are tiny (a fraction of a second, the robot only stands), so nothing here depends on
the controller walking well: the tests check plumbing, logging, checkpoints and exact resume.
"""
from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensordict import TensorDict
from hydra import compose, initialize_config_dir

from b4lc_torch.checkpoints import CheckpointError, load_checkpoint
from b4lc_torch.control.reflexes.cfv import CFVSlot, load_cfv_checkpoint
from b4lc_torch.control.controller import B4LC
from b4lc_torch.control.presets import load_config
from b4lc_torch.trainers import ConfigError, make_trainer
from b4lc_torch.trainers import cfv_problem
from b4lc_torch.trainers import pso as pso_mod

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
TINY = 0.3  # s of simulated time per episode: the robot is still standing

PSO_TINY = ["trainer=pso", "trainer.n_particles=4", f"trainer.time_limit={TINY}",
            "trainer.base_controller=hand_tuned", "trainer.workers=1"]
# The paper's protocol (the defaults: raw returns, one terrain per exploration, best sigma of all
# episodes, the ankle alone) with two explorations per update.
EMRL_TINY = ["trainer=emrl", "trainer.K=2", "trainer.episodes=4", f"trainer.time_limit={TINY}",
             "trainer.base_controller=hand_tuned", "trainer.eval_every=1", "trainer.num_best=3",
             "trainer.eval_episodes=1"]


def make_cfg(run_dir: Path, *overrides: str, logger: str = "none"):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):
        return compose("train", overrides=[f"run_dir={run_dir}", "progress=false", f"logger={logger}",
                                           *overrides])


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def strip_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


# ------------------------------------------------------------------------------ PSO
@pytest.fixture(scope="module")
def pso_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("pso") / "run"
    trainer = make_trainer(make_cfg(run_dir, *PSO_TINY, "trainer.iterations=2", logger="csv"))
    summary = trainer.train()
    return run_dir, trainer, summary


def test_pso_run_writes_outputs(pso_run):
    run_dir, trainer, summary = pso_run
    rows = read_rows(run_dir / "pso.csv")
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    for r in rows:
        assert float(r["min"]) <= float(r["mean"]) <= float(r["max"]) <= float(r["best_so_far"]) + 1e-9
    assert float(rows[1]["best_so_far"]) >= float(rows[0]["best_so_far"])
    # TorchRL CSV logger mirror
    assert (run_dir / "logs" / "pso" / "scalars" / "pso" / "best_so_far.csv").is_file()
    # Fig. 6
    png = run_dir / "fig6_pso.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # preset: the base preset with motor_patterns.params replaced by the best position
    preset = load_config(run_dir / "optimized.yaml")
    base = load_config("hand_tuned")
    best = summary["best_position"].tolist()
    assert preset["motor_patterns"]["params"] == pytest.approx(best, abs=0, rel=0)
    assert {k: v for k, v in preset.items() if k != "motor_patterns"} == \
        {k: v for k, v in base.items() if k != "motor_patterns"}
    assert float(summary["best_fitness"]) == pytest.approx(float(rows[-1]["best_so_far"]), rel=1e-12)
    lo, hi = trainer.settings.bounds.lower, trainer.settings.bounds.upper
    assert all(l <= x <= h for x, l, h in zip(best, lo, hi))


def test_pso_checkpoint_loads_weights_only(pso_run):
    run_dir, trainer, _ = pso_run
    path = run_dir / "checkpoint.pt"
    ck = torch.load(path)  # default weights_only=True
    torch.load(path, weights_only=True)
    assert ck["kind"] == "pso" and ck["iteration"] == 2
    assert ck["config"]["trainer"]["n_particles"] == 4 and ck["config"]["seed"] == 0
    assert torch.equal(ck["searcher"]["swarm"]["position"], trainer.searcher.state_dict()["swarm"]["position"])
    assert len(ck["history"]["pso"]) == 2
    assert not list(run_dir.glob(".checkpoint.pt.tmp*"))  # atomic write left no temp file


def test_pso_resume_is_exact(pso_run, tmp_path):
    run_dir_a, trainer_a, _ = pso_run
    run_b = tmp_path / "b"
    first = make_trainer(make_cfg(run_b, *PSO_TINY, "trainer.iterations=1"))
    first.train()
    assert load_checkpoint(run_b / "checkpoint.pt", "pso")["iteration"] == 1
    resumed = make_trainer(make_cfg(run_b, *PSO_TINY, "trainer.iterations=2", "resume=true"))
    assert resumed.searcher.iteration == 1
    resumed.train()
    sa, sb = trainer_a.searcher.state_dict(), resumed.searcher.state_dict()
    for key in sa["swarm"]:
        assert torch.equal(sa["swarm"][key], sb["swarm"][key]), key
    assert torch.equal(sa["global_best_position"], sb["global_best_position"])
    assert torch.equal(sa["global_best_fitness"], sb["global_best_fitness"])
    assert torch.equal(sa["rng_state"], sb["rng_state"]) and sa["iteration"] == sb["iteration"] == 2
    assert strip_timing(read_rows(run_dir_a / "pso.csv")) == strip_timing(read_rows(run_b / "pso.csv"))
    # a resumed run must keep the searcher settings
    with pytest.raises(ConfigError, match=r"trainer\.c1"):
        make_trainer(make_cfg(run_b, *PSO_TINY, "trainer.iterations=3", "trainer.c1=1.0", "resume=true"))


def test_motor_params_reach_every_step(monkeypatch):
    """("b4lc", "motor_params") set on the reset tensordict is seen by the controller at every step."""
    problem = pso_mod.MotorPatternProblem(load_config("hand_tuned"), steps=30, time_limit=0.02,
                                          weights=(1.0, 1.0, 1.0, 1.0), v_ref=1.2)
    positions = torch.tensor([[0.1, 0.7, 0.2, 0.1, 0.5, 0.3], [0.5, 0.8, 0.9, 0.3, 0.6, 0.8]], dtype=torch.float64)
    seen = []
    forward = problem.policy.motor_patterns.forward

    def spy(t_lp, t_ahs, params=None):
        seen.append(params)
        return forward(t_lp, t_ahs, params)

    monkeypatch.setattr(problem.policy.motor_patterns, "forward", spy)
    out = problem.evaluate(positions, seed=0)
    assert out["fitness"].shape == (2,)
    assert len(seen) == int(out["control_steps"][0]) >= 10
    assert all(p is not None and torch.equal(p, positions.float()) for p in seen)


# ------------------------------------------------------------------------------ EM-RL
@pytest.fixture(scope="module")
def emrl_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("emrl") / "run"
    trainer = make_trainer(make_cfg(run_dir, *EMRL_TINY))
    summary = trainer.train()
    return run_dir, trainer, summary


def test_emrl_run_writes_outputs(emrl_run):
    run_dir, trainer, summary = emrl_run
    rows = read_rows(run_dir / "emrl_episodes.csv")
    assert [(int(r["update"]), int(r["k"])) for r in rows] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert all(float(r["return"]) > 0 and float(r["explore_scale"]) > 0 for r in rows)
    assert all(float(r["raw_return"]) == float(r["return"]) for r in rows)  # no common terrain
    evals = read_rows(run_dir / "emrl_eval.csv")
    assert [(int(r["update"]), int(r["episodes"])) for r in evals] == [(-1, 0), (0, 2), (1, 4)]  # theta_0 first
    assert (run_dir / "fig7_emrl.png").read_bytes()[:4] == b"\x89PNG"
    ck = torch.load(run_dir / "checkpoint.pt")
    assert ck["kind"] == "emrl" and ck["iteration"] == 2
    assert ck["loss"]["_extra_state"]["memory_return"].shape == (4,)
    assert trainer.loss.update_count == 2 and trainer.loss.num_episodes == 4


def test_emrl_resume_is_exact(emrl_run, tmp_path):
    run_dir_a, trainer_a, _ = emrl_run
    run_b = tmp_path / "b"
    overrides = [o for o in EMRL_TINY if not o.startswith("trainer.episodes")]
    make_trainer(make_cfg(run_b, *overrides, "trainer.episodes=2")).train()
    resumed = make_trainer(make_cfg(run_b, *overrides, "trainer.episodes=4", "resume=true"))
    assert resumed.loss.update_count == 1
    resumed.train()
    sa, sb = trainer_a.loss.state_dict(), resumed.loss.state_dict()
    for key in sa:
        if key != "_extra_state":
            assert torch.equal(sa[key], sb[key]), key
    ea, eb = sa["_extra_state"], sb["_extra_state"]
    for key, value in ea.items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, eb[key]), key
        else:
            assert value == eb[key], key
    assert strip_timing(read_rows(run_dir_a / "emrl_episodes.csv")) == \
        strip_timing(read_rows(run_b / "emrl_episodes.csv"))
    assert read_rows(run_dir_a / "emrl_eval.csv") == read_rows(run_b / "emrl_eval.csv")


def test_load_cfv_checkpoint(emrl_run):
    run_dir, trainer, _ = emrl_run
    slot = load_cfv_checkpoint(run_dir / "checkpoint.pt")
    assert isinstance(slot, CFVSlot) and not slot.training
    assert torch.equal(slot.net.theta.detach(), trainer.net.theta.detach())
    state = torch.randn(3, 2, 3) * torch.tensor([0.2, 1.0, 0.5])
    err, integral = torch.zeros(3, 1), torch.zeros(3, 1)
    out = slot(state, err, integral)
    assert out.shape == (3, 2)
    assert torch.allclose(out, trainer.net(state))
    # per-robot theta (the batched-theta forward used by K exploratory episodes)
    theta = torch.randn(3, slot.n_params)
    slot.set_episode_theta(theta)
    assert torch.allclose(slot(state, err, integral)[1], trainer.net(state[1:2], theta[1:2])[0])
    slot.set_episode_theta(None)
    # fits the controller's cfv slot
    B4LC(load_config("hand_tuned"), cfv=slot)


def test_emrl_selection_script_follows_an_output_through_the_update(emrl_run, capsys):
    """scripts/emrl_selection.py: each explored theta_k's output averaged over the RBF centres, the
    thirds by it, and per sigma how far the best sigma of each window lie above the window's mean;
    an output the run's CFV lacks is a one-line error."""
    import importlib.util
    import re

    spec = importlib.util.spec_from_file_location("emrl_selection", ROOT / "scripts" / "emrl_selection.py")
    sel = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sel)
    run_dir, trainer, _ = emrl_run
    value, memory = sel.explored_outputs(load_checkpoint(run_dir / "checkpoint.pt", kind="emrl"), "ankle")
    theta = trainer.loss.state_dict()["_extra_state"]["memory_theta"]
    centres = trainer.net.basis.centers[:, None, :].expand(-1, 2, -1)
    by_hand = [float(trainer.net(centres, t)[:, 0].mean()) for t in theta]
    assert np.allclose(value, by_hand, atol=1e-6) and list(memory["episode_id"]) == [0, 1, 2, 3]
    ranked = {"iteration": np.array([0, 0, 1, 1]), "return": np.array([0.0, 1.0, 2.0, 3.0])}
    # update 0 sees its 2 episodes (best 2: no selection), update 1 all 4 (best 2: 2.5 against 1.5)
    assert sel.selection_differential(np.arange(4.0), ranked, 2, None) == (0.5, 0.5)
    assert sel.selection_differential(np.arange(4.0), ranked, 1, 1) == (0.5, 1.0)  # best 1 of each update
    assert sel.main([str(run_dir), "--output", "ankle", "--sigma", "1", "4"]) == 0
    out = capsys.readouterr().out
    assert "4 explorations" in out and "lowest  third" in out
    assert re.search(r"sigma   4: best of the window minus the window [+-]0\.0000", out)  # all 4: no selection
    assert sel.main([str(run_dir), "--output", "clearance"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--output clearance" in err[0]


def test_emrl_with_a_placement_output_learns_and_loads_both_outputs(tmp_path):
    """trainer.placement_scale adds the swing foot-placement output: theta holds two blocks of
    the RBF features, the checkpoint rebuilds the same two-output network, and the slot fits
    the controller."""
    run_dir = tmp_path / "run"
    tiny = [o for o in EMRL_TINY if not o.startswith("trainer.placement_scale")]
    trainer = make_trainer(make_cfg(run_dir, *tiny, "trainer.placement_scale=0.004",
                                    "trainer.max_placement=0.1", "trainer.episodes=2",
                                    "trainer.eval_every=0", "compile=false"))
    trainer.train()
    n = trainer.net.n_features
    assert trainer.net.n_outputs == 2 and trainer.net.theta.shape == (2 * n,)
    slot = load_cfv_checkpoint(run_dir / "checkpoint.pt")
    assert torch.equal(slot.net.theta.detach(), trainer.net.theta.detach())
    assert slot.net.output_scale == (1.0, 0.004) and slot.net.max_torque == (60.0, 0.1)
    state = torch.randn(3, 2, 3) * torch.tensor([0.2, 1.0, 0.5])
    out = slot(state, torch.zeros(3, 1), torch.zeros(3, 1))
    assert out.shape == (3, 2, 2) and torch.allclose(out, trainer.net(state))
    B4LC(load_config("hand_tuned"), cfv=slot)
    with pytest.raises(ConfigError, match="trainer.placement_scale"):
        make_trainer(make_cfg(tmp_path / "bad", *tiny, "trainer.placement_scale=-1"))


def test_emrl_clearance_output_is_the_third_and_needs_the_placement(tmp_path):
    """trainer.clearance_scale adds a third output (swing knee flexion) after the placement's:
    theta holds three blocks with their own scales and clamps; alone it is a one-line error."""
    tiny = [o for o in EMRL_TINY if not o.startswith(("trainer.placement_scale", "trainer.clearance_scale"))]
    trainer = make_trainer(make_cfg(tmp_path / "run", *tiny, "trainer.placement_scale=0.004",
                                    "trainer.max_placement=0.1", "trainer.clearance_scale=0.02",
                                    "trainer.max_clearance=0.5", "compile=false"))
    net = trainer.net
    assert net.n_outputs == 3 and net.theta.shape == (3 * net.n_features,)
    assert net.output_scale == (1.0, 0.004, 0.02) and net.max_torque == (60.0, 0.1, 0.5)
    trainer.problem.close()
    with pytest.raises(ConfigError, match="trainer.clearance_scale: needs trainer.placement_scale"):
        make_trainer(make_cfg(tmp_path / "bad", *tiny, "trainer.placement_scale=null", "trainer.clearance_scale=0.02"))


def test_emrl_return_per_step_setting(tmp_path):
    """trainer.return_per=step (beyond the paper) scores the explorations by xcom_return_per_step,
    time by Eq. (11)'s xcom_return; another value is a one-line error naming the setting."""
    from b4lc_torch import metrics as M

    for value, returns in (("step", M.xcom_return_per_step), ("time", M.xcom_return)):
        trainer = make_trainer(make_cfg(tmp_path / value, *EMRL_TINY, f"trainer.return_per={value}", "compile=false"))
        assert trainer.settings.return_per == value and trainer.problem._metrics[3] is returns
        trainer.problem.close()
    with pytest.raises(ConfigError, match="trainer.return_per"):
        make_trainer(make_cfg(tmp_path / "bad", *EMRL_TINY, "trainer.return_per=steps"))


def test_load_cfv_checkpoint_errors(emrl_run, pso_run, tmp_path):
    def one_line(excinfo):
        msg = str(excinfo.value)
        assert "\n" not in msg and "weights_only" not in msg  # no advice to load unsafely
        return msg

    with pytest.raises(CheckpointError, match="not found") as e:
        load_cfv_checkpoint(tmp_path / "missing.pt")
    one_line(e)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupted") as e:
        load_cfv_checkpoint(bad)
    one_line(e)
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(bytes(range(256)) * 4)  # unpickles to an unsupported opcode
    with pytest.raises(CheckpointError, match="corrupted") as e:
        load_cfv_checkpoint(garbage)
    one_line(e)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes((emrl_run[0] / "checkpoint.pt").read_bytes()[:300])
    with pytest.raises(CheckpointError, match="corrupted"):
        load_cfv_checkpoint(truncated)
    with pytest.raises(CheckpointError, match="'pso' checkpoint") as e:
        load_cfv_checkpoint(pso_run[0] / "checkpoint.pt")
    one_line(e)
    other = tmp_path / "other.pt"
    torch.save({"theta": torch.zeros(3)}, other)
    with pytest.raises(CheckpointError, match="not a b4lc_torch trainer checkpoint"):
        load_cfv_checkpoint(other)
    ck = torch.load(emrl_run[0] / "checkpoint.pt")
    ck["cfv"]["theta"] = torch.zeros(7)
    wrong = tmp_path / "wrong_layout.pt"
    torch.save(ck, wrong)
    with pytest.raises(CheckpointError, match="theta has shape") as e:
        load_cfv_checkpoint(wrong)
    one_line(e)


# ------------------------------------------------------------------------ config checks
@pytest.fixture
def no_simulation(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("simulation started despite a bad config")

    monkeypatch.setattr("b4lc_torch.envs.batched.make_env", forbidden)


@pytest.mark.parametrize("overrides, key", [
    (["trainer=pso", "trainer.n_particles=1"], r"trainer\.n_particles"),
    (["trainer=pso", "trainer.bounds.T_a2=[0.9,0.6]"], r"trainer\.bounds\.T_a2: lower 0\.9 must be < upper 0\.6"),
    (["trainer=pso", "trainer.bounds.A_h=[0.0,1.5]"], r"trainer\.bounds\.A_h"),
    (["trainer=pso", "trainer.iterations=0"], r"trainer\.iterations"),
    (["trainer=pso", "trainer.time_limit=-1"], r"trainer\.time_limit"),
    (["trainer=pso", "trainer.bound_handling=wrap"], r"trainer\.bound_handling"),
    (["trainer=pso", "trainer.base_controller=nope"], r"trainer\.base_controller"),
    (["trainer=pso", "logger=wandb"], r"^logger"),
    (["trainer=emrl", "trainer.K=0"], r"trainer\.K"),
    (["trainer=emrl", "trainer.K=3", "trainer.episodes=4"], r"trainer\.episodes: must be a multiple"),
    (["trainer=emrl", "trainer.decay=1.5"], r"trainer\.decay"),
    (["trainer=emrl", "trainer.rbf.low=[0.5,0,0]", "trainer.rbf.high=[0.3,2,1]"], r"trainer\.rbf\.low"),
    (["trainer=emrl", "trainer.rbf.centers_per_dim=[5,5]"], r"trainer\.rbf\.centers_per_dim"),
    (["trainer=emrl", "trainer.reward_gain=0"], r"trainer\.reward_gain"),
    (["trainer=emrl", "trainer.memory_updates=0"], r"trainer\.memory_updates"),
    (["trainer=emrl", "trainer.density=0"], r"trainer\.density"),
])
def test_bad_config_fails_before_simulating(tmp_path, no_simulation, overrides, key):
    with pytest.raises(ConfigError, match=key):
        make_trainer(make_cfg(tmp_path / "run", *overrides))
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_run_dir_guards(pso_run, tmp_path, no_simulation):
    with pytest.raises(ConfigError, match="no checkpoint"):
        make_trainer(make_cfg(tmp_path / "empty", *PSO_TINY, "resume=true"))
    with pytest.raises(ConfigError, match="already holds a checkpoint"):
        make_trainer(make_cfg(pso_run[0], *PSO_TINY))
    with pytest.raises(CheckpointError, match="'pso' checkpoint"):  # emrl resume on a PSO run
        make_trainer(make_cfg(pso_run[0], *[o for o in EMRL_TINY], "resume=true"))


# ------------------------------------------------------------------------------ plots / CLI
def test_fig7_groups_raw_returns_where_logged():
    from b4lc_torch.plots import group_returns
    d = {"update": np.array([0.0, 0.0, 1.0, 1.0]), "return": np.array([0.9, 1.1, 0.8, 1.2]),
         "raw_return": np.array([90.0, 110.0, 160.0, 240.0])}
    g = group_returns(d)
    np.testing.assert_allclose(g["mean"], [100.0, 200.0])
    np.testing.assert_allclose(g["episodes"], [2, 4])
    d["raw_return"] = np.full(4, np.nan)  # a log from before raw_return was written
    np.testing.assert_allclose(group_returns(d)["mean"], [1.0, 1.0])


def test_fig7_has_a_walking_steps_panel_where_logged(tmp_path):
    """Fig. 7 adds a panel of walking steps per episode (explored, grouped, and the mean policy's)
    when the episode log has them: Eq. (14)'s return alone mixes falls with ΔXcom."""
    import struct

    from b4lc_torch.plots import group_returns, plot_emrl

    def write(path, rows):
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

    episodes = [{"update": u, "return": 10.0 + u, "walking_steps": 20 + 2 * u} for u in (0, 0, 1, 1)]
    np.testing.assert_allclose(group_returns({k: np.array([r[k] for r in episodes], float) for k in episodes[0]},
                                             column="walking_steps")["mean"], [20.0, 22.0])
    write(tmp_path / "e.csv", episodes)
    write(tmp_path / "v.csv", [{"episodes": n, "return": 10.0 + n, "walking_steps": 25.0 + n} for n in (0, 2, 4)])
    write(tmp_path / "old.csv", [{k: v for k, v in r.items() if k != "walking_steps"} for r in episodes])

    def height(png):
        return struct.unpack(">I", png.read_bytes()[20:24])[0]  # the PNG's IHDR height

    two = plot_emrl(tmp_path / "e.csv", tmp_path / "two.png", tmp_path / "v.csv")
    one = plot_emrl(tmp_path / "old.csv", tmp_path / "one.png", tmp_path / "v.csv")
    assert height(two) > 1.3 * height(one)


def test_plot_script_redraws(pso_run, emrl_run):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import plot as plot_script
    finally:
        sys.path.pop(0)
    for run_dir, fig in ((pso_run[0], "fig6_pso.png"), (emrl_run[0], "fig7_emrl.png")):
        (run_dir / fig).unlink()
        assert plot_script.main([str(run_dir)]) == 0
        assert (run_dir / fig).is_file()
    assert plot_script.main([str(emrl_run[0]), "--group", "4"]) == 0


def test_train_cli_end_to_end(tmp_path):
    """An experiment overlay with overrides on top; the checkpoint records the experiment."""
    run_dir = tmp_path / "cli"
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "experiment=pso_heel", "trainer.iterations=1",
           "trainer.n_particles=2", "trainer.time_limit=0.2", "trainer.final_validation=1", "compile=false",
           f"run_dir={run_dir}", "progress=false", "logger=csv"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    for name in ("pso.csv", "checkpoint.pt", "fig6_pso.png", "optimized.yaml", ".hydra/config.yaml"):
        assert (run_dir / name).is_file(), name
    config = torch.load(run_dir / "checkpoint.pt")["config"]
    assert config["trainer"]["n_particles"] == 2 and config["trainer"]["k6"] == 5000  # pso_heel's
    assert config["experiment"] == "pso_heel"
    assert yaml.safe_load((run_dir / "optimized.yaml").read_text())["motor_patterns"]["params"]


def test_train_cli_config_error_is_printed_once(tmp_path):
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "train.py"), "trainer=pso",
                          "trainer.n_particles=1", f"run_dir={tmp_path / 'bad'}"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert "config error: trainer.n_particles" in bad.stderr
    assert (bad.stdout + bad.stderr).count("trainer.n_particles") == 1, bad.stdout + bad.stderr
    unknown = subprocess.run([sys.executable, str(ROOT / "scripts" / "train.py"), "trainer=pso",
                              "trainer.n_partcle=3", f"run_dir={tmp_path / 'bad2'}"],
                             cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert unknown.returncode != 0 and "trainer.n_partcle" in unknown.stderr  # the schema, at compose


def test_default_configs_match_paper(tmp_path, no_simulation):
    """trainer=pso and trainer=emrl are the paper's protocol (Sec. V-A, V-B)."""
    s = make_trainer(make_cfg(tmp_path / "p", "trainer=pso")).settings
    assert (s.n_particles, s.iterations, s.switch_iteration, s.steps, s.v_ref) == (20, 200, 160, 30, 1.2)
    assert (s.w_global, s.w_local, s.episodes_per_particle, s.final_validation) == (0.9, 0.4, 1, 0)
    assert (s.k5, s.k6, s.k7) == (0.0, 0.0, 0.0)  # Eq. (5) alone
    assert s.bounds.lower == pso_mod.PAPER_BOUNDS.lower and s.bounds.upper == pso_mod.PAPER_BOUNDS.upper
    em = make_trainer(make_cfg(tmp_path / "e", "trainer=emrl")).settings
    assert (em.K, em.terrains, em.common_terrain, em.memory_updates, em.num_best, em.episodes) == \
        (1, 1, False, None, 10, 500)
    assert (em.n_outputs, em.return_per, em.max_height, em.steps, em.base_controller) == \
        (1, "time", 0.04, 30, "optimized")
    assert em.init_std > 0  # theta_0 "initialized randomly"
    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):
        assert compose("train", overrides=["trainer=emrl"]).run_dir == "outputs/emrl/seed0"


#: Settings of a shipped checkpoint that are no longer settings, with the behaviour the code has now.
REMOVED_SETTINGS = {"relative_to": "explorations", "max_episodes": None}


@pytest.mark.parametrize("experiment, checkpoint, seed", [("emrl_rough9cm", "cfv_rough.pt", 0),
                                                          ("emrl_quick10cm", "cfv_rough_quick.pt", 0),
                                                          ("emrl_paper8cm", "cfv_paper.pt", 2)])
def test_experiment_composes_to_the_settings_of_its_checkpoint(experiment, checkpoint, seed):
    """configs/experiment/<name>.yaml over the paper's defaults gives the settings stored in the
    shipped checkpoint (cfv_rough_quick.pt's preset was named hand_tuned when it was trained: the
    controller it stores is today's hand_tuned_quick)."""
    from b4lc_torch.trainers.settings import EMRLSettings, as_dict, load_settings

    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):
        cfg = compose("train", overrides=[f"experiment={experiment}", f"seed={seed}"])
    ck = load_checkpoint(ROOT / "checkpoints" / checkpoint, "emrl")
    stored = dict(ck["config"]["trainer"])
    for key, now in REMOVED_SETTINGS.items():  # in the checkpoints of runs before their removal
        assert stored.pop(key, now) == now, key
    composed = as_dict(load_settings(EMRLSettings, cfg.trainer))
    if checkpoint == "cfv_rough_quick.pt":
        assert ck["controller_config"] == load_config(composed["base_controller"]) == load_config("hand_tuned_quick")
        stored["base_controller"] = composed["base_controller"]
    assert {k: v for k, v in composed.items() if k in stored} == stored
    # a key absent from the stored settings is one the shipped run did not use
    assert {k: composed[k] for k in composed if k not in stored} in (
        {}, {"return_per": "time", "clearance_scale": None, "max_clearance": 0.5})
    assert cfg.seed == ck["config"]["seed"] == seed
    # the shipped reflex loads, and the overlay builds a network of its layout
    from b4lc_torch.control.reflexes.cfv import cfv_layout

    slot = load_cfv_checkpoint(ROOT / "checkpoints" / checkpoint)
    built = cfv_layout(cfv_problem.cfv_network(load_settings(EMRLSettings, cfg.trainer), 0))
    assert {k: v for k, v in built.items() if k != "theta"} == {k: v for k, v in ck["cfv"].items() if k != "theta"}
    assert built["theta"].shape == slot.net.theta.shape


def test_every_experiment_composes(no_simulation, tmp_path):
    for path in sorted((CONFIGS / "experiment").glob("*.yaml")):
        make_trainer(make_cfg(tmp_path / path.stem, f"experiment={path.stem}"))


@pytest.mark.parametrize("section, key", [({"n_partcle": 3}, "trainer.n_partcle"),
                                          ({"rbf": {"width": 1.0}}, "trainer.rbf.width"),
                                          ({"hip_clearance_scale": 0.02}, "trainer.hip_clearance_scale")])
def test_unknown_trainer_key_is_a_one_line_error_naming_it(tmp_path, no_simulation, section, key):
    name = "pso" if "n_partcle" in section else "emrl"
    cfg = {"run_dir": str(tmp_path / "run"), "trainer": {"name": name, **section}}
    with pytest.raises(ConfigError) as err:
        make_trainer(cfg)
    assert str(err.value).startswith(f"{key}: ") and "\n" not in str(err.value)
    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):  # the schema, at compose
        with pytest.raises(Exception, match=key.split(".")[-1]):
            compose("train", overrides=[f"trainer={name}", f"{key}=1"])


def test_wrong_type_is_a_one_line_error_naming_the_key(tmp_path, no_simulation):
    cfg = {"run_dir": str(tmp_path / "run"), "trainer": {"name": "emrl", "K": "eight"}}
    with pytest.raises(ConfigError, match=r"^trainer\.K: Value 'eight' of type 'str' could not be converted"):
        make_trainer(cfg)
    with initialize_config_dir(config_dir=str(CONFIGS), version_base=None):
        with pytest.raises(Exception, match="trainer.common_terrain"):
            compose("train", overrides=["trainer=emrl", "trainer.common_terrain=maybe"])


def test_resume_check_follows_the_mutable_fields():
    from b4lc_torch.trainers.settings import EMRLSettings, PPOSettings, PSOSettings, mutable_keys

    assert {"episodes", "eval_every", "workers", "backend"} <= mutable_keys(EMRLSettings)
    assert not {"K", "num_best", "rbf", "max_height"} & mutable_keys(EMRLSettings)
    assert {"iterations", "export_preset", "final_validation"} <= mutable_keys(PSOSettings)
    assert "frames" in mutable_keys(PPOSettings) and "actor_lr" not in mutable_keys(PPOSettings)


def test_emrl_stops_at_convergence(tmp_path):
    """converge_tol: the run ends once theta stopped moving for converge_patience updates."""
    overrides = [o for o in EMRL_TINY if not o.startswith("trainer.episodes")]
    trainer = make_trainer(make_cfg(tmp_path / "c", *overrides, "trainer.episodes=20",
                                    "trainer.converge_tol=1e9", "trainer.converge_patience=2"))
    trainer.train()
    assert trainer.loss.update_count == 2 and trainer.converged()
    never = make_trainer(make_cfg(tmp_path / "n", *overrides, "trainer.episodes=4"))
    assert not never.converged()


def test_pso_episodes_per_particle_average():
    """episodes_per_particle=m: particle p's fitness is the mean over robots p*m .. p*m+m-1."""
    from b4lc_torch.control import load_config

    kwargs = dict(steps=30, time_limit=1.2, weights=(1.0, 1.0, 5.0, 0.02), v_ref=1.2)
    pos = torch.tensor([[0.3, 0.7, 0.2, 0.2, 0.5, 0.2], [0.1, 0.8, 0.9, 0.3, 0.6, 0.9]])
    two = pso_mod.MotorPatternProblem(load_config("hand_tuned"), episodes=2, **kwargs).evaluate(pos, 7)
    one = pso_mod.MotorPatternProblem(load_config("hand_tuned"), **kwargs).evaluate(
        pos.repeat_interleave(2, dim=0), 7)
    assert two.batch_size == (2,)
    for key in ("fitness", "f1", "f2", "f3", "f4"):
        expected = one[key].to(torch.float64).view(2, 2).nanmean(1)
        torch.testing.assert_close(two[key], expected, equal_nan=True)
    assert torch.equal(two["fell"], one["fell"].to(torch.float64).view(2, 2).mean(1))


def test_pso_gait_term_subtracts_k7_times_the_walk_violation():
    """trainer.k7 (beyond the paper): the fitness loses k7 * f7, f7 the episode's walk_violation
    (a gait report outside WALK_BOUNDS costs, one inside costs nothing); off, f7 is NaN."""
    kwargs = dict(steps=4, time_limit=4.0, weights=(1.0, 1.0, 5.0, 0.02), v_ref=1.2)
    pos = torch.tensor([[0.3, 0.7, 0.459, 0.224, 0.464, 0.186], [0.3, 0.7, 0.0, 0.224, 0.464, 0.05]])
    off = pso_mod.MotorPatternProblem(load_config("hand_tuned"), **kwargs).evaluate(pos, 7)
    on = pso_mod.MotorPatternProblem(load_config("hand_tuned"), gait_weight=2.0, **kwargs).evaluate(pos, 7)
    assert torch.isnan(off["f7"]).all() and torch.isfinite(on["f7"]).all() and (on["f7"] >= 0).all()
    assert on["f7"][1] > on["f7"][0]  # weak Active Hip Swing, no Leg Propel: further from a walk
    torch.testing.assert_close(on["fitness"], off["fitness"] - 2.0 * on["f7"].to(off["fitness"].dtype))


def test_emrl_density_reaches_the_terrain(tmp_path, monkeypatch):
    """trainer.density: the structures per m² of every training episode's ground."""
    seen = []
    from b4lc_torch.envs import batched

    real = batched.make_env

    def spy(*args, **kwargs):
        seen.append(kwargs.get("density"))
        return real(*args, **kwargs)

    monkeypatch.setattr("b4lc_torch.envs.batched.make_env", spy)
    assert make_trainer(make_cfg(tmp_path / "d0", *EMRL_TINY)).settings.density == 1.2  # the task's
    trainer = make_trainer(make_cfg(tmp_path / "d", *EMRL_TINY, "trainer.density=3.0"))
    trainer.problem.run(None, seed=0, n=1)
    assert seen == [3.0]


def test_emrl_memory_window_reaches_the_loss(tmp_path):
    assert make_trainer(make_cfg(tmp_path / "w", *EMRL_TINY, "trainer.memory_updates=4")).loss.memory_updates == 4
    assert make_trainer(make_cfg(tmp_path / "all", *EMRL_TINY)).loss.memory_updates is None  # the paper


@pytest.mark.parametrize("terrains", [1, 2])
def test_emrl_common_terrain_relative_returns(tmp_path, terrains):
    """common_terrain: the K explorations on the same M terrains, each return relative to the
    mean of the K explorations' on its terrain, averaged over the M terrains."""
    overrides = [o for o in EMRL_TINY if not o.startswith("trainer.episodes")]
    trainer = make_trainer(make_cfg(tmp_path / "t", *overrides, "trainer.episodes=2",
                                    "trainer.common_terrain=true", f"trainer.terrains={terrains}"))
    calls = []
    run = trainer.problem.run

    def spy(theta, seed, n=None, terrain_seed=None):
        out = run(theta, seed, n, terrain_seed)
        calls.append((theta.clone(), seed, terrain_seed, out))
        return out

    trainer.problem.run = spy
    theta_k = trainer.loss.explore(2)
    res = trainer.run_explorations(theta_k, 0)
    theta, seed, terrain, out = calls[0]
    m = terrains
    assert theta.shape[0] == 2 * m  # K=2, each on M terrains
    assert torch.equal(theta[::m], theta_k)
    assert torch.equal(terrain, (seed + torch.arange(m)).repeat(2))
    ret = out["return"].view(2, m)
    torch.testing.assert_close(res["return"], (ret / ret.mean(0)).mean(1))
    torch.testing.assert_close(res["raw_return"], ret.mean(1))  # Eq. (11), for Fig. 7
    assert res.batch_size == (2,)
    trainer.problem.run = run
    trainer.step()
    assert trainer.loss.num_episodes == 2
    assert torch.isfinite(trainer.loss.memory["episode_return"]).all()


def test_pso_final_validation_picks_the_best_mean(tmp_path):
    """final_validation=V: personal bests + global best rerun V times; the best mean is exported."""
    trainer = make_trainer(make_cfg(tmp_path / "v", *PSO_TINY, "trainer.iterations=1",
                                    "trainer.final_validation=3"))
    trainer.step()
    swarm = trainer.searcher.swarm
    calls = []

    def fake_evaluate(positions, seed):
        calls.append((positions.clone(), seed))
        f = torch.zeros(len(positions))
        f[3:6] = torch.tensor([5.0, 7.0, 6.0])  # candidate 1 (personal best 1): mean 6
        f[0] = 100.0                            # candidate 0: one lucky run, mean 33.3 ...
        f[1:3] = -1e9                           # ... but two falls
        fell = torch.zeros(len(positions), dtype=torch.bool)  # bool, as the real problem's
        fell[4] = True
        return TensorDict({"fitness": f, "fell": fell}, batch_size=[len(positions)])

    trainer.problem.evaluate = fake_evaluate
    best, summary = trainer.validate()
    positions, _ = calls[0]
    assert len(positions) == 3 * (4 + 1)  # V runs of 4 personal bests + the global best
    assert torch.equal(positions[::3][:4], swarm["best_position"])
    assert summary["candidate"] == 1 and summary["mean_fitness"] == pytest.approx(6.0)
    assert summary["fell"] == pytest.approx(1 / 3)
    assert torch.equal(best, swarm["best_position"][1])
    out = trainer.finish()
    preset = yaml.safe_load(out["preset"].read_text())
    assert preset["motor_patterns"]["params"] == pytest.approx(best.tolist())
    assert out["validation"]["candidate"] == 1


def test_mean_policy_evaluation_reuses_its_terrains(emrl_run):
    """Every mean-policy evaluation runs the same terrains, so the same theta scores the same
    (also the run's own last evaluation) and Fig. 7's curve follows theta."""
    _, trainer, _ = emrl_run
    n, theta = trainer.settings.eval_episodes, trainer.net.theta
    first = cfv_problem.mean_policy_row(trainer.problem, trainer.seed, n, theta)
    assert cfv_problem.mean_policy_row(trainer.problem, trainer.seed, n, theta) == first
    last = read_rows(trainer.run_dir / "emrl_eval.csv")[-1]  # the final theta, logged by the run
    assert float(last["return"]) == pytest.approx(first["return"])
