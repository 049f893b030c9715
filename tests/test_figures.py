"""Figs. 8-10 (``b4lc_torch.plots``) from a synthetic rollout, and ``scripts/figures.py`` end to end."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from b4lc_torch import plots
from b4lc_torch.control.phases import HEEL_STRIKE, LEG_SWING, PROPULSION, STABILIZATION, WEIGHT_ACCEPTANCE

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "figures.py"
T, DT, PERIOD = 400, 0.002, 100


def _phases(shift: int) -> torch.Tensor:
    """One leg's phase sequence: WA 20, ST 20, PR 10, LS 40, HS 10 rows per 100-row cycle."""
    one = [WEIGHT_ACCEPTANCE] * 20 + [STABILIZATION] * 20 + [PROPULSION] * 10 + [LEG_SWING] * 40 + [HEEL_STRIKE] * 10
    seq = torch.tensor(one * (T // PERIOD + 2))
    return seq[PERIOD - shift:PERIOD - shift + T + 1]


def synthetic_rollout(done_at: int = T - 1) -> TensorDict:
    ph = torch.stack([_phases(0), _phases(PERIOD // 2)], -1)  # [T + 1, 2]
    t = torch.arange(T, dtype=torch.float64) * DT
    w = 2 * torch.pi * t / (PERIOD * DT)
    action = torch.zeros(T, 21)
    for i, col in enumerate((4, 10, 2, 8)):
        action[:, col] = (50 + 10 * i) * torch.sin(w + i * torch.pi / 2)
    nxt = ph[1:]
    done = torch.zeros(T, 1, dtype=torch.bool)
    done[done_at] = True
    pelvis = torch.zeros(T, 3)
    pelvis[:, 2] = 0.95 + 0.02 * torch.cos(2 * w)
    td = TensorDict({
        "time": t[:, None], "action": action, "pelvis_pos": pelvis,
        "b4lc": {"phase": ph[:-1], "delta_xcom": 0.1 * torch.sin(w)[:, None].float(),
                 "activity": {"leg_propel": (ph[:-1] == PROPULSION).float(),
                              "active_hip_swing": (ph[:-1] == LEG_SWING).float()}},
        "next": {"time": (t + DT)[:, None], "done": done, "terminated": done.clone(),
                 "b4lc": {"phase": nxt}},
    }, batch_size=[T])
    return td.unsqueeze(0)


def _png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_functions_write_pngs(tmp_path):
    td = synthetic_rollout()
    other = synthetic_rollout(done_at=300)
    other["action"] *= 0.5
    assert _png(plots.plot_gait_cycle_torques({"non-optimized": td, "optimized": other}, tmp_path / "f8.png"))
    assert _png(plots.plot_gait_cycle_torques({"only": td}, tmp_path / "f8_single.png"))
    assert _png(plots.plot_pelvis_height(td, tmp_path / "f9.png"))
    assert _png(plots.plot_xcom_correction(td, tmp_path / "f10.png"))


def test_episodes_to_fraction_is_the_first_evaluation_at_90_percent_of_the_final():
    e = {"episodes": np.array([0.0, 16, 32, 48, 64]), "return": np.array([5.0, 12, 19, 17, 20])}
    assert plots.episodes_to_fraction(e) == 32  # 19 >= 0.9 * 20, 12 is not
    assert plots.episodes_to_fraction(e, fraction=0.5) == 16
    assert math.isnan(plots.episodes_to_fraction({"episodes": np.empty(0), "return": np.empty(0)}))
    assert plots.mean_policy_summary(e).endswith("5 after 0 episodes, 20 after 64; 90 % of the final value first after 32 episodes")
    assert plots.mean_policy_summary({}) == "no mean-policy evaluation"


def test_plots_without_complete_cycle(tmp_path):
    td = synthetic_rollout(done_at=60)  # heel strikes at rows 0 and 50 only: no complete cycle
    assert _png(plots.plot_gait_cycle_torques({"short": td}, tmp_path / "f8.png"))
    assert _png(plots.plot_pelvis_height(td, tmp_path / "f9.png"))
    assert _png(plots.plot_xcom_correction(td, tmp_path / "f10.png"))


def _run(tmp_path, *overrides):
    env = {**os.environ, "HYDRA_FULL_ERROR": "0", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run([sys.executable, str(SCRIPT), f"hydra.run.dir={tmp_path / 'hydra'}", "compile=false",
                           *overrides],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300, env=env)


def test_figures_script_smoke(tmp_path):
    out = tmp_path / "figs"
    proc = _run(tmp_path, "episodes=1", "steps=2", "time_limit=1.5", f"out_dir={out}")
    assert proc.returncode == 0, proc.stderr
    for name in (plots.FIG8, plots.FIG9, plots.FIG10):
        assert _png(out / name) and str(out / name) in proc.stdout
    assert "hand_tuned, robots 0-0" in proc.stderr  # the rollout's progress bar


def test_figures_script_unknown_preset(tmp_path):
    proc = _run(tmp_path, "controller=hand_tuned", "compare=no_such_preset", "episodes=1")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "no_such_preset" in lines[0]


def _write_run(run_dir, prefix, returns):
    run_dir.mkdir()
    rows = ["update,episode,return,raw_return,fell"] + [f"{i // 2},{i},{r / 100},{r},{i % 2}" for i, r in enumerate(returns)]
    (run_dir / f"{prefix}_episodes.csv").write_text("\n".join(rows) + "\n")
    (run_dir / f"{prefix}_eval.csv").write_text("update,episodes,return\n0,2,100.0\n1,4,150.0\n")


def test_learning_curves_of_two_trainers_in_one_figure(tmp_path):
    from b4lc_torch.plots import plot_learning_curves

    _write_run(tmp_path / "emrl", "emrl", [100, 120, 130, 160])
    _write_run(tmp_path / "ppo", "ppo", [90, 95, 140, 150])
    (tmp_path / "emrl" / ".hydra").mkdir()
    (tmp_path / "emrl" / ".hydra" / "config.yaml").write_text("trainer:\n  name: emrl\n  terrains: 2\n")
    from b4lc_torch.plots import _episodes_per_row
    assert _episodes_per_row(tmp_path / "emrl") == 2 and _episodes_per_row(tmp_path / "ppo") == 1
    out = plot_learning_curves({"emrl": tmp_path / "emrl", "ppo": tmp_path / "ppo"}, tmp_path / "cmp.png")
    assert out.is_file() and out.stat().st_size > 1000
    script = Path(__file__).resolve().parents[1] / "scripts" / "plot.py"
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "emrl"), str(tmp_path / "nope"),
                           "--compare", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "nope" in proc.stderr


def test_compared_runs_of_the_same_folder_name_keep_apart():
    import importlib.util

    spec = importlib.util.spec_from_file_location("plot_script", Path(__file__).resolve().parents[1] / "scripts" / "plot.py")
    plot = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plot)
    dirs = [Path("outputs/emrl/seed0"), Path("outputs/ppo/seed0"), Path("outputs/emrl/seed1")]
    assert list(plot.run_labels(dirs)) == ["emrl/seed0", "ppo/seed0", "emrl/seed1"]
    assert list(plot.run_labels(dirs[:1] + dirs[2:])) == ["seed0", "seed1"]
