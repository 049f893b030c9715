"""``scripts/tune_reflexes.py``: a tiny search writes a preset that loads; bad keys are one-line errors."""
import subprocess
import sys
from pathlib import Path

import yaml

from b4lc_torch.control import load_controller

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "tune_reflexes.py"


def run(tmp_path, *args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)


def test_tiny_gait_search_writes_a_preset_within_its_ranges(tmp_path):
    out = tmp_path / "walk.yaml"
    proc = run(tmp_path, "--preset", "hand_tuned_run", "--particles", "2", "--seeds", "1", "--seconds", "1.0",
               "--iterations", "1", "--gait-weight", "1", "--range", "knee.swing_angle=0.9:1.0", "motor_patterns.params.5=0.1:0.2",
               "phases.min_double_support=0.0:0.1", "--output", str(out))
    assert proc.returncode == 0, proc.stderr
    preset = yaml.safe_load(out.read_text())
    assert 0.9 <= preset["knee"]["swing_angle"] <= 1.0
    assert 0.1 <= preset["motor_patterns"]["params"][5] <= 0.2
    assert 0.0 <= preset["phases"]["min_double_support"] <= 0.1  # optional, absent from hand_tuned_run
    assert out.read_text().startswith("# Searched from hand_tuned_run: python scripts/tune_reflexes.py")
    load_controller(out)


def test_unknown_key_and_bad_range_are_one_line_errors(tmp_path):
    proc = run(tmp_path, "--range", "knee.nope=0:1")
    assert proc.returncode != 0 and proc.stderr.strip().splitlines()[-1] == \
        "error: 'knee.nope' is not a value of preset 'hand_tuned' (an optional key needs its --range)"
    proc = run(tmp_path, "--preset", "hand_tuned_run", "--gains", "ankle.stance_angle")
    assert proc.returncode != 0 and "'ankle.stance_angle' is not a value" in proc.stderr.strip().splitlines()[-1]
    proc = run(tmp_path, "--range", "knee.swing_angle=1:0")
    assert proc.returncode != 0 and "low must be below high" in proc.stderr
