"""Per-episode metrics and summaries of real rollouts (:mod:`b4lc_torch.metrics.summary`): keys and
shapes, not walking quality."""
import math

import torch

from b4lc_torch import metrics as M
from b4lc_torch.metrics.table1 import table1


def test_run_episodes_smoke():
    from b4lc_torch.evaluation import run_episodes

    td = run_episodes("hand_tuned", task="walk", episodes=2, seed=3, steps=30, time_limit=0.4)
    B, T = td.batch_size
    assert B == 2 and 1 <= T <= 201
    mask = M.episode_mask(td)
    assert mask.shape == (2, T) and bool(M.episode_mask(td)[:, 0].all())
    terms = M.fitness(td)
    assert all(terms[k].shape == (2,) for k in ("f1", "f2", "f3", "f4", "fitness"))
    assert torch.isfinite(terms["fitness"]).all()
    assert M.xcom_return(td, k=5.0).shape == (2,)
    assert table1(td).batch_size == (2,)
    assert M.normalised_cycle(td, lambda x: M.joint_torques(x, M.ANKLE_COLUMNS))["mean"].shape == (2, 100)
    result = M.summarise(td, seed=3, steps=30)
    assert [e["seed"] for e in result["episodes"]] == [3, 4]
    assert all(tuple(e) == M.EPISODE_KEYS for e in result["episodes"])
    assert tuple(result["summary"]) == M.SUMMARY_KEYS + ("falls",) + tuple("fall_" + k for k in M.FALL_KEYS)
    assert result["summary"]["falls"] == 0 and result["summary"]["fall_end_peak_speed"] is None


def test_gait_report_keys_give_the_whole_episode_summary():
    """rollout_batch(keys=FITNESS_KEYS + GAIT_REPORT_KEYS) gives the same per-episode summary and
    gait term as the whole rollout (the PSO's k7 reads only these)."""
    from b4lc_torch.control import load_controller
    from b4lc_torch.rollout import rollout_batch

    full = rollout_batch(load_controller("hand_tuned"), "walk", 2, 5, time_limit=7, step_limit=8)
    kept = full.select(*M.FITNESS_KEYS, *M.GAIT_REPORT_KEYS)
    for a, b in zip(M.summarise(full, steps=8)["episodes"], M.summarise(kept, steps=8)["episodes"]):
        assert a["steps"] == 8
        for k, v in a.items():
            assert v == b[k] or (isinstance(v, float) and math.isnan(v) and math.isnan(b[k])), k
    assert torch.equal(M.episode_walk_violations(full, steps=8), M.episode_walk_violations(kept, steps=8))
    assert set(kept.keys(True, True)) < set(full.keys(True, True))
