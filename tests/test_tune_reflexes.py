"""``scripts/tune_reflexes.py``: a tiny search writes a preset that loads; bad keys are one-line errors."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import torch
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


def _script():
    spec = importlib.util.spec_from_file_location("tune_reflexes", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_table1_term_is_the_mean_column_relative_to_the_reference():
    """The ``--table1-weight`` penalty is w times the mean Table I column over its reference: twice
    the reference halves it, and the preset's own columns are finite after a few seconds of walking."""
    tr = _script()
    base = tr.load_config("hand_tuned")
    names = ["posture.kp_pitch"]
    gains = torch.tensor([[900.0], [700.0]], dtype=torch.float64)
    reference = tr.preset_table1(base, names, 2, 5.0, seed=3, cfv="off", task="walk", max_height=None)
    assert reference.shape == (4,) and torch.isfinite(reference).all() and (reference > 0).all()
    kwargs = dict(seeds=1, seconds=5.0, seed=11, cfv="off", names=names)
    plain = tr.evaluate(base, gains, **kwargs)
    once = plain - tr.evaluate(base, gains, table1_weight=1.0, table1_base=reference, **kwargs)
    half = plain - tr.evaluate(base, gains, table1_weight=1.0, table1_base=2 * reference, **kwargs)
    assert (once > 0).all()
    torch.testing.assert_close(half, once / 2, rtol=1e-5, atol=1e-5)  # the fitness sums float32 terms
