"""``scripts/benchmark.py`` end to end on a few steps: every row simulates the same physics work
and the ratios between rows are reported, including the per-control-step ceiling of row (a)."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_rows_and_ratios(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--steps", "640",
                           "--repeats", "1", "--sizes", "2", "32", "--no-policy", "--output", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(out.read_text())
    configs = [r["config"] for r in result["rows"]]
    assert configs[0] == "(a) mujoco.rollout"
    assert "(a) mujoco.rollout, 2 steps a call" in configs
    assert {"(b) make_env", "(c) DMControlWrapper"} <= set(configs)
    for r in result["rows"]:
        assert r["physics_steps"] == 640, r  # same physics work in every row
        assert r["physics_steps_per_s"] > 0
    assert {"b(N=32) / a(all cores)", "b(N=32) / c", "b(N=32) / a(2 steps a call)"} <= set(result["ratios"])


def test_interleaved_ratio_pairs_the_closed_loop_with_its_ceiling():
    sys.path.insert(0, str(ROOT / "scripts"))
    import benchmark

    r = benchmark.interleaved_ratio("walk", n=2, steps=400, seed=0, repeats=1, rounds=3, nthread=2,
                                    policy_factory=benchmark.b4lc_factory(False))
    assert r["N"] == 2 and r["rounds"] == 3 and len(r["ratios"]) == 3
    assert 0 < r["min"] <= r["median"] <= r["max"]


def test_replayed_ceiling_simulates_the_closed_loops_states():
    """Row (a) of a closed loop's states and controls ends where the loop ended (else it raises);
    other controls do not."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import benchmark

    loop = benchmark.policy_workload(benchmark.b4lc_factory(False), "walk", 2, 2000, 0)
    initial, controls, final = loop.record()
    loop.finish()
    assert controls.shape[:3] == (500, 2, 2) and np.abs(controls).max() > 0  # B4LC's torques
    benchmark.rollout_workload("walk", 2000, 2, 0, batch=2, replay=(initial, controls, final)).finish()
    with pytest.raises(RuntimeError, match="final states"):
        benchmark.rollout_workload("walk", 2000, 2, 0, batch=2, replay=(initial, 0 * controls, final))
