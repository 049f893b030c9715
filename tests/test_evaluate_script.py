"""``scripts/evaluate.py`` end to end: the JSON schema, and the one-line error of a bad preset."""
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "evaluate.py"
GAIT_KEYS = {"flight_fraction", "double_support_fraction", "stance_fraction", "step_time", "step_length",
             "peak_grf_bw", "stance_knee_flexion", "swing_knee_flexion", "pelvis_excursion"}
EPISODE_KEYS = {"seed", "steps", "fell", "mean_speed", "velocity_deviation_pct",
                "ankle_torque_per_cycle", "hip_torque_per_cycle", "xcom_deviation_per_cycle",
                "contact_time", "end_peak_speed", "end_swing_contact"} | GAIT_KEYS
SUMMARY_KEYS = {"success_rate", "mean_speed", "velocity_deviation_pct", "ankle_torque_per_cycle",
                "hip_torque_per_cycle", "xcom_deviation_per_cycle",
                "contact_time", "falls", "fall_end_peak_speed", "fall_end_swing_contact"} | GAIT_KEYS


def run(tmp_path, *overrides):
    env = {**os.environ, "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, str(SCRIPT), f"hydra.run.dir={tmp_path / 'hydra'}",
                           "compile=false", *overrides], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, env=env)


def is_number_or_null(v):
    return v is None or isinstance(v, (int, float)) and not isinstance(v, bool)


def test_evaluate_writes_json(tmp_path):
    out = tmp_path / "eval.json"
    proc = run(tmp_path, "episodes=2", "steps=1", "time_limit=1.0", f"output={out}", "baseline=null")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert set(result) == {"episodes", "summary"}
    assert len(result["episodes"]) == 2
    for i, e in enumerate(result["episodes"]):
        assert set(e) == EPISODE_KEYS
        assert e["seed"] == i and isinstance(e["steps"], int) and isinstance(e["fell"], bool)
        assert all(is_number_or_null(e[k]) for k in EPISODE_KEYS - {"seed", "steps", "fell"})
    assert set(result["summary"]) == SUMMARY_KEYS
    assert 0.0 <= result["summary"]["success_rate"] <= 1.0
    assert all(is_number_or_null(v) for v in result["summary"].values())
    assert result["summary"]["falls"] == sum(e["fell"] for e in result["episodes"])
    assert "success rate" in proc.stdout and "gait report" in proc.stdout
    assert "robots 0-1" in proc.stderr and "2/2" in proc.stderr  # the progress bar of the batch


def test_unknown_preset_is_a_one_line_error(tmp_path):
    proc = run(tmp_path, "controller=no_such_preset", "episodes=1")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "no_such_preset" in lines[0]
    assert "Traceback" not in proc.stdout + proc.stderr


def test_evaluate_prints_table1_with_baseline(tmp_path):
    out = tmp_path / "eval.json"
    proc = run(tmp_path, "episodes=2", "steps=2", "time_limit=2.0", f"output={out}", "cfv=off",
               "controller=optimized", "baseline=hand_tuned")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert set(result) == {"episodes", "summary", "baseline", "table1", "paired"}
    assert result["baseline"]["controller"] == "hand_tuned"
    assert set(result["paired"]) == {"ankle_torque_per_cycle", "hip_torque_per_cycle", "velocity_deviation_pct",
                                     "xcom_deviation_per_cycle", "success"}
    assert "paired per seed" in proc.stdout and "McNemar" in proc.stdout
    assert set(result["table1"]) == {"before", "after", "improvement"}
    assert "improvement" in proc.stdout and "before (hand_tuned)" in proc.stdout
    csv_rows = (tmp_path / "eval.csv").read_text().splitlines()
    assert csv_rows[0] == "row,controller,metric,mean,std,n" and len(csv_rows) == 1 + 4 + 4 + 4


def test_missing_checkpoint_is_a_one_line_error(tmp_path):
    proc = run(tmp_path, "checkpoint=no/such/cfv.pt", "episodes=1", "baseline=null")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "cfv.pt" in lines[0]


def test_bad_density_is_a_one_line_error(tmp_path):
    proc = run(tmp_path, "task=rough", "density=-1", "episodes=1", "baseline=null", "cfv=off")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "'density'" in lines[0]


def test_ablation_switches_a_motor_pattern_off_and_names_a_bad_one(tmp_path):
    out = tmp_path / "eval.json"
    proc = run(tmp_path, "episodes=1", "steps=1", "time_limit=1.0", f"output={out}", "baseline=null",
               "ablate=[leg_propel]")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())["ablate"] == ["leg_propel"]
    assert "without leg_propel" in proc.stdout
    proc = run(tmp_path, "episodes=1", "baseline=null", "ablate=[knee]")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "ablate" in lines[0] and "'knee'" in lines[0]


def test_baseline_cfv_names_the_baselines_cfv(tmp_path):
    out = tmp_path / "eval.json"
    proc = run(tmp_path, "episodes=1", "steps=1", "time_limit=1.0", f"output={out}", "cfv=pi",
               "baseline=hand_tuned", "baseline_cfv=off")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    assert result["baseline"]["cfv"] == "off" and "hand_tuned cfv off" in proc.stdout


def test_a_baseline_equal_to_the_controller_runs_once_and_prints_no_table1(tmp_path):
    out = tmp_path / "eval.json"
    proc = run(tmp_path, "episodes=1", "steps=1", "time_limit=1.0", f"output={out}", "baseline=hand_tuned")
    assert proc.returncode == 0, proc.stderr
    assert "is the controller itself: no Table I" in proc.stdout and "Table I" not in proc.stdout.replace(
        "no Table I", "")
    assert set(json.loads(out.read_text())) == {"episodes", "summary"}


def test_episodes_below_one_is_an_error_naming_episodes(tmp_path):
    proc = run(tmp_path, "episodes=0")
    assert proc.returncode == 2 and proc.stderr.strip() == "error: episodes: must be an integer >= 1, got 0"


def test_steps_task_names_the_step_and_a_bad_height_is_a_one_line_error(tmp_path):
    proc = run(tmp_path, "task=steps", "step_height=-0.10", "episodes=1", "steps=1", "time_limit=1.0",
               "baseline=null")
    assert proc.returncode == 0, proc.stderr
    assert "steps 1 x -0.1 m: 1 episodes" in proc.stdout
    proc = run(tmp_path, "task=steps", "step_height=0.5", "episodes=1", "baseline=null")
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "'step_height'" in lines[0]
