"""Pushes timed from cyclic walking (``CyclicPush``), the push / slope options of
``scripts/evaluate.py`` and a tiny ``scripts/push_sweep.py`` run."""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from b4lc_torch import evaluation as E
from b4lc_torch import metrics as M
from b4lc_torch.control import load_controller
from b4lc_torch.perturbations import CyclicPush
from suites.readings import GRAVITY

ROOT = Path(__file__).resolve().parents[1]


def script(tmp_path, name, *args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / name), *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HYDRA_FULL_ERROR": "0"})


def evaluate(tmp_path, *overrides):
    return script(tmp_path, "evaluate.py", f"hydra.run.dir={tmp_path / 'hydra'}", "compile=false",
                  "baseline=null", *overrides)


def test_push_starts_its_time_after_each_robots_cyclic_walking():
    controller = load_controller("hand_tuned")
    run = dict(task="walk", episodes=2, seed=0, steps=None, time_limit=1.6)
    reference = E.run_episodes(controller, **run)
    push = CyclicPush([0.0, 300.0, 0.0], time=torch.tensor([0.1, 0.2]), duration=0.05)
    pushed = E.run_episodes(controller, on_step=push, **run)
    t = pushed.get("time")[..., 0].double()
    first_cyclic = M.cyclic_walking(reference).double().argmax(1)
    assert torch.equal(push.cyclic_start, t.gather(1, first_cyclic[:, None])[:, 0])
    assert torch.allclose(push.push_start, push.cyclic_start + torch.tensor([0.1, 0.2], dtype=torch.float64))
    assert push.pushed.all()
    # Identical until the push; the first control step that starts at the push time feels it.
    for b in range(2):
        changed = (pushed.get(("next", "com_vel"))[b] != reference.get(("next", "com_vel"))[b]).any(-1)
        first = int(torch.nonzero(changed)[0])
        assert abs(float(t[b, first]) - float(push.push_start[b])) < 1e-5
        gained = pushed.get(("next", "com_vel"))[b, first + 25, 1] - reference.get(("next", "com_vel"))[b, first + 25, 1]
        assert float(gained) == pytest.approx(300.0 * 0.05 / (M.body_weight() / GRAVITY), rel=0.15)


@pytest.mark.parametrize("overrides, setting", [(["push_force=[1,2]"], "push_force"),
                                                (["task=slope", "slope_deg=45"], "slope_deg")])
def test_bad_push_or_slope_is_a_one_line_error(tmp_path, overrides, setting):
    proc = evaluate(tmp_path, "episodes=1", *overrides)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1
    assert lines[0].startswith("error:") and setting in lines[0]


def test_evaluate_push_reaches_the_robots(tmp_path):
    out = tmp_path / "eval.json"
    proc = evaluate(tmp_path, "episodes=1", "steps=30", "time_limit=2.0", "push_force=[0,3000,0]",
                    "push_time=0.0", "push_duration=0.2", f"output={out}")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["push"] == {"force": [0.0, 3000.0, 0.0], "time": 0.0, "duration": 0.2, "pushed": 1}
    assert result["episodes"][0]["fell"]  # 8 m/s sideways in 0.2 s
    assert "1 of 1 robots pushed" in proc.stdout


def test_push_sweep_over_the_stride_writes_a_row_per_phase_and_its_figure(tmp_path):
    out = tmp_path / "sweep.json"
    proc = script(tmp_path, "push_sweep.py", "--no-compile", "--episodes", "1", "--forces", "300",
                  "--directions", "forward-left", "backward", "--slopes", "--push-step", "0",
                  "--phase-bins", "2", "--steps", "4", "--time-limit", "2.2", "--output", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["push"]["phases"] == [0.25, 0.75]
    push = [r for r in result["rows"] if r["kind"] == "push"]
    assert sorted((r["direction"], r["phase"]) for r in push) == [
        ("backward", 0.25), ("backward", 0.75), ("forward-left", 0.25), ("forward-left", 0.75)]
    assert all(r["episodes"] == 1 and r["pushed"] == 1 for r in push)
    no_push = next(r for r in result["rows"] if r["kind"] == "no push")
    assert no_push["episodes"] == 2  # one robot per phase
    assert out.with_name("sweep_phase.png").stat().st_size > 0
    assert "stride phase 0.75" in proc.stdout


def test_stride_time_interpolates_within_each_step():
    """Phase 0.25 is halfway between strikes k and k+1, 0.75 halfway between k+1 and k+2."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import push_sweep

    td = E.run_episodes("hand_tuned", task="walk", episodes=1, seed=0, steps=4, time_limit=4.0,
                        keys=push_sweep.KEYS)
    strikes = torch.nonzero((M.heel_strikes(td) & M.cyclic_walking(td)[..., None])[0], as_tuple=True)[0]
    t = td.get("time").reshape(1, -1)[0].double()
    start = t[torch.nonzero(M.cyclic_walking(td)[0])[0, 0]]
    for phase, (a, b) in [(0.0, (0, 0)), (0.25, (0, 1)), (0.75, (1, 2))]:
        time, _ = push_sweep.stride_time(td, 0, torch.tensor([phase]))
        expected = 0.5 * (t[strikes[a]] + t[strikes[b]]) - start
        assert float(time[0]) == pytest.approx(float(expected))


def test_push_sweep_writes_its_table(tmp_path):
    out = tmp_path / "docs" / "sweep.json"
    proc = script(tmp_path, "push_sweep.py", "--no-compile", "--episodes", "2", "--forces", "300",
                  "--directions", "left", "--slopes", "-5", "--push-step", "0", "--steps", "5",
                  "--time-limit", "1.7", "--output", str(out))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    rows = {(r["kind"], r["direction"], r["slope_deg"]): r for r in result["rows"]}
    assert set(rows) == {("no push", None, None), ("push", "left", None), ("slope", None, -5.0)}
    assert rows["push", "left", None]["pushed"] == 2 and rows["push", "left", None]["force"] == 300.0
    assert all(0.0 <= r["rate"] <= 1.0 and r["episodes"] == 2 for r in result["rows"])
    with open(out.with_suffix(".csv"), newline="") as f:
        assert len(list(csv.DictReader(f))) == 3
    assert out.with_suffix(".png").stat().st_size > 0
    assert "force (N)" in proc.stdout and "walk rate" in proc.stdout
