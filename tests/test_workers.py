"""Robot batches split over worker processes (b4lc_torch.workers): the same episodes, bit for bit."""
from __future__ import annotations

import functools

import pytest
import torch

from b4lc_torch.control.presets import load_config
from b4lc_torch.trainers import make_trainer
from b4lc_torch.trainers import pso as pso_mod
from b4lc_torch.workers import RobotWorkers, split_robots
from test_trainers import EMRL_TINY, PSO_TINY, make_cfg, read_rows, strip_timing

PSO_PROBLEM = dict(steps=30, time_limit=1.2, weights=(1.0, 1.0, 5.0, 0.2), v_ref=1.2)


@pytest.mark.parametrize("n,parts", [(1, 1), (1, 2), (5, 2), (20, 2), (7, 3), (4, 8)])
def test_split_robots_covers_the_batch_in_order(n, parts):
    shares = split_robots(n, parts)
    assert len(shares) == min(n, parts)
    assert shares[0][0] == 0 and shares[-1][1] == n
    assert all(b > a for a, b in shares) and all(s[1] == t[0] for s, t in zip(shares, shares[1:]))
    sizes = [b - a for a, b in shares]
    assert max(sizes) - min(sizes) <= 1


def test_pso_problem_split_over_workers_is_bit_identical():
    """Robot i keeps its seed and its parameters in whichever process it runs."""
    pos = torch.tensor([[0.3, 0.7, 0.5, 0.2, 0.7, 0.2], [0.1, 0.8, 0.9, 0.3, 0.6, 0.9],
                        [0.5, 0.6, 0.1, 0.0, 0.4, 0.6]])
    one = pso_mod.MotorPatternProblem(load_config("hand_tuned"), **PSO_PROBLEM)
    two = pso_mod.MotorPatternProblem(load_config("hand_tuned"), workers=2, **PSO_PROBLEM)
    try:
        a = one.evaluate(pos, 11)
        b = two.evaluate(pos, 11)
    finally:
        two.close()
    assert set(a.keys()) == set(b.keys())
    for key in a.keys():  # bit for bit; f7 (the gait term, off here) is NaN in both
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, equal_nan=True, msg=key)
    assert a["control_steps"][0] == 600  # 1.2 s (the time limit) of 2 ms control steps


def test_worker_errors_reach_the_caller():
    workers = RobotWorkers(functools.partial(pso_mod.MotorPatternProblem, load_config("hand_tuned"),
                                             **PSO_PROBLEM), 2)
    try:
        with pytest.raises(AttributeError, match="no_such_method"):
            workers.run("no_such_method", 0, 4)
    finally:
        workers.close()
    with pytest.raises(RuntimeError, match="after close"):
        workers.run("robot_fitness", 0, 4)


@pytest.mark.parametrize("tiny", [PSO_TINY, EMRL_TINY], ids=["pso", "emrl"])
def test_training_with_two_workers_logs_the_same_rows(tmp_path, tiny):
    """trainer.workers=2 runs the same episodes as one process: the same logged learning curve."""
    iterations = "trainer.iterations=2" if tiny is PSO_TINY else "trainer.episodes=4"
    tables = ("pso",) if tiny is PSO_TINY else ("emrl_episodes", "emrl_eval")
    rows = {}
    for workers in (1, 2):
        trainer = make_trainer(make_cfg(tmp_path / f"w{workers}", *tiny, iterations,
                                        f"trainer.workers={workers}"))
        assert trainer.settings.workers == workers
        trainer.train()
        rows[workers] = [strip_timing(read_rows(trainer.logger.path(t))) for t in tables]
    assert rows[1] == rows[2] and all(rows[1])
