"""Metric definitions of ``b4lc_torch.fitness`` on hand-built rollouts, and one env smoke test."""
import math

import pytest
import torch
from tensordict import TensorDict

from b4lc_torch import fitness as F
from b4lc_torch.control.modes import CYCLIC_WALKING, INITIATION
from b4lc_torch.control.phases import LEG_SWING, STABILIZATION, WEIGHT_ACCEPTANCE
from b4lc_torch.objectives.emrl import episode_return, reward_from_xcom


def make_td(B=2, T=60, dt=0.005):
    """A synthetic rollout with every key the metrics read: zeros, cyclic walking, no done."""
    t = torch.arange(T, dtype=torch.float32)[None, :, None].expand(B, T, 1)
    z = lambda *s, dtype=torch.float32: torch.zeros(B, T, *s, dtype=dtype)  # noqa: E731
    return TensorDict({
        "time": t * dt, "step_count": z(1), "com_vel": z(3), "action": z(21),
        ("b4lc", "delta_xcom"): z(1), ("b4lc", "lock_hip_torque"): z(2),
        ("b4lc", "phase"): z(2, dtype=torch.int64),
        ("next", "time"): (t + 1) * dt, ("next", "step_count"): z(1),
        ("next", "b4lc", "phase"): z(2, dtype=torch.int64),
        ("next", "b4lc", "mode"): torch.full((B, T, 1), CYCLIC_WALKING, dtype=torch.int64),
        ("next", "done"): z(1, dtype=torch.bool), ("next", "terminated"): z(1, dtype=torch.bool),
        ("next", "truncated"): z(1, dtype=torch.bool),
    }, batch_size=[B, T])


def set_heel_strikes(td, b, leg, rows):
    """Leg ``leg`` of robot ``b`` swings, and switches to weight acceptance at each of ``rows``."""
    T = td.batch_size[1]
    nxt = torch.full((T,), LEG_SWING, dtype=torch.int64)
    for r in rows:
        nxt[r:r + 3] = WEIGHT_ACCEPTANCE
        nxt[r + 3:r + 6] = STABILIZATION
    prev = torch.cat([nxt.new_tensor([LEG_SWING]), nxt[:-1]])
    td["next", "b4lc", "phase"][b, :, leg] = nxt
    td["b4lc", "phase"][b, :, leg] = prev


def end_at(td, b, row, terminated=True):
    td["next", "done"][b, row] = True
    td["next", "terminated" if terminated else "truncated"][b, row] = True


# -- episode bookkeeping ----------------------------------------------------------------------

def test_episode_mask_up_to_first_done():
    td = make_td(B=3, T=10)
    end_at(td, 0, 5)
    end_at(td, 0, 8)          # a second episode after the auto-reset: ignored
    end_at(td, 1, 9, terminated=False)
    mask = F.episode_mask(td)
    assert mask.shape == (3, 10) and mask.dtype == torch.bool
    assert mask[0].tolist() == [True] * 6 + [False] * 4
    assert mask[1].all() and mask[2].all()


def test_walking_steps_and_fell_ignore_rows_after_done():
    td = make_td(B=3, T=10)
    td["next", "step_count"][:] = torch.arange(10.0)[None, :, None]
    end_at(td, 0, 4)                              # fell after 4 steps
    td["next", "step_count"][0, 5:] = 99.0        # new episode: ignored
    end_at(td, 1, 6, terminated=False)            # step / time limit
    td["next", "terminated"][1, 8] = True         # after the first done: ignored
    assert F.walking_steps(td).tolist() == [4.0, 6.0, 9.0]
    assert F.fell(td).tolist() == [True, False, False]


@pytest.mark.parametrize("dt,k", [(0.002, 13), (0.005, 5), (0.001, 25), (0.025, 1), (0.05, 1)])
def test_sample_stride(dt, k):
    assert F.sample_stride(dt) == k


def test_sample_mask_and_control_dt():
    td = make_td(B=1, T=23, dt=0.005)
    assert F.control_dt(td) == pytest.approx(0.005)
    end_at(td, 0, 17)
    assert torch.nonzero(F.sample_mask(td)[0]).flatten().tolist() == [0, 5, 10, 15]


# -- fitness, Eqs. (5)-(9) ---------------------------------------------------------------------

def test_f1_f2_accumulate_xcom_at_25ms_over_valid_steps():
    td = make_td(B=2, T=50, dt=0.005)          # k = 5 rows per 25 ms sample
    dx = torch.full((50,), 99.0)               # between samples: must not count
    dx[::5] = -0.1                             # |ΔXcom| = 0.1 at the samples
    td["b4lc", "delta_xcom"][:] = dx[None, :, None]
    td["next", "step_count"][:] = 4.0
    end_at(td, 0, 24)                          # robot 0: rows 0..24, samples 0,5,10,15,20
    terms = F.fitness_terms(td)
    assert terms["f1"].tolist() == [4.0, 4.0]
    assert terms["f2"].tolist() == pytest.approx([0.5 / 4, 1.0 / 4])
    assert terms["n_samples"].tolist() == [5, 10]


def test_f2_guard_when_no_walking_step():
    td = make_td(B=1, T=20, dt=0.025)          # every row is a sample
    td["b4lc", "delta_xcom"][:] = 0.2
    end_at(td, 0, 9)
    terms = F.fitness_terms(td)
    assert terms["f1"].item() == 0.0
    assert math.isfinite(terms["f2"].item()) and terms["f2"].item() == pytest.approx(10 * 0.2)


def test_f3_only_cyclic_walking_samples():
    td = make_td(B=2, T=40, dt=0.025)
    td["next", "b4lc", "mode"][:, :10] = INITIATION   # standing start at 0 m/s: excluded
    td["com_vel"][:, 10:, 0] = 1.0
    td["next", "b4lc", "mode"][1] = INITIATION        # robot 1 never walks
    terms = F.fitness_terms(td, v_ref=1.2)
    assert terms["f3"][0].item() == pytest.approx(0.2 ** 2)
    assert terms["n_cyclic"].tolist() == [30, 0]
    assert terms["f3"][1].item() == pytest.approx(1.2 ** 2)   # no cyclic walking: V_ref^2


def test_f4_mean_lock_hip_torque_both_legs():
    td = make_td(B=1, T=30, dt=0.002)
    td["b4lc", "lock_hip_torque"][:] = torch.tensor([-3.0, 1.0])
    td["b4lc", "lock_hip_torque"][0, 21:] = 1000.0     # after the fall: ignored
    end_at(td, 0, 20)
    assert F.fitness_terms(td)["f4"].item() == pytest.approx(4.0)


def test_f5_sagittal_hip_and_ankle_torque_per_walking_step_at_25ms():
    td = make_td(B=1, T=50, dt=0.005)                   # k = 5 rows per 25 ms sample
    td["action"][..., list(F.HIP_COLUMNS)] = torch.tensor([-10.0, 20.0])
    td["action"][..., list(F.ANKLE_COLUMNS)] = torch.tensor([5.0, -1.0])
    td["action"][:, 1::5] = 500.0                       # between samples: not counted
    td["action"][..., 0] = 999.0                        # another joint: not counted
    td["action"][0, 25:] = 1000.0                       # after the fall: ignored
    td["next", "step_count"][:] = 3.0
    end_at(td, 0, 24)                                   # samples 0, 5, 10, 15, 20
    assert F.fitness_terms(td)["f5"].item() == pytest.approx(5 * 36.0 / 3)
    k = dict(k1=1.0, k2=0.0, k3=0.0, k4=0.0)
    assert (F.fitness(td, **k)["fitness"] - F.fitness(td, **k, k5=0.5)["fitness"]).item() == pytest.approx(30.0)


def test_f6_squared_error_of_the_mean_cyclic_speed():
    td = make_td(B=2, T=50, dt=0.005)
    speed = torch.where(torch.arange(50) % 2 == 0, 0.6, 1.4)   # swings ±0.4 about 1.0 m/s
    td["com_vel"][..., 0] = speed
    td["com_vel"][1, :, 0] = 1.2
    terms = F.fitness_terms(td, v_ref=1.2)
    assert terms["f6"][0].item() == pytest.approx(0.04)         # the mean, not the swing
    assert terms["f3"][0].item() == pytest.approx(0.04 + 0.16)  # the samples' squared error
    assert terms["f6"][1].item() == pytest.approx(0.0)
    k = dict(k1=0.0, k2=0.0, k3=0.0, k4=0.0, v_ref=1.2)
    assert F.fitness(td, **k, k6=100.0)["fitness"][0].item() == pytest.approx(-4.0)


def test_flight_fraction_counts_cyclic_rows_with_no_foot_down():
    td = make_td(B=2, T=20, dt=0.002)
    force = torch.zeros(2, 20, 4)
    force[:, :, 0] = 500.0                     # left heel down throughout ...
    force[0, 10:15, 0] = 0.0                   # ... but robot 0 flies for 5 rows
    force[0, 12, 3] = 0.5                      # a touch below the threshold is still flight
    td["next", "foot_force"] = force
    td["next", "b4lc", "mode"][:, :4] = INITIATION  # not cyclic walking: not counted
    end_at(td, 1, 9, terminated=False)
    force[1, 10:] = 0.0                        # robot 1's rows after its episode: ignored
    out = F.flight_fraction(td)
    assert out[0].item() == pytest.approx(5 / 16)
    assert out[1].item() == 0.0
    td["next", "b4lc", "mode"][:] = INITIATION
    assert torch.isnan(F.flight_fraction(td)).all()


def test_contact_time_is_foot_contact_per_heel_strike_in_cyclic_walking():
    td = make_td(B=2, T=40, dt=0.002)
    set_heel_strikes(td, 0, 0, [5])
    set_heel_strikes(td, 0, 1, [20])
    force = torch.zeros(2, 40, 4)
    force[0, 2:15, 0] = 300.0                  # left heel: 10 of its rows in cyclic walking
    force[0, 20:26, 3] = 300.0                 # right toe: 6 rows ...
    force[0, 22, 3] = 0.5                      # ... one below the threshold: a bounce, not a step
    force[1, :, :2] = 300.0                    # robot 1: a foot down throughout, no heel strike
    td["next", "foot_force"] = force
    td["next", "b4lc", "mode"][:, :5] = INITIATION  # not cyclic walking: not counted
    out = F.contact_time(td)
    assert out[0].item() == pytest.approx((10 + 5) * 0.002 / 2)
    assert torch.isnan(out[1])


def test_fitness_eq5_weights_and_signs():
    td = make_td(B=3, T=40, dt=0.025)
    td["next", "step_count"][:] = torch.tensor([5.0, 5.0, 10.0])[:, None, None]
    td["b4lc", "delta_xcom"][:] = torch.tensor([0.1, 0.3, 0.1])[:, None, None]
    td["com_vel"][..., 0] = 1.0
    td["b4lc", "lock_hip_torque"][:] = 2.0
    k = dict(k1=2.0, k2=3.0, k3=5.0, k4=0.5)
    out = F.fitness(td, **k, v_ref=1.2)
    for key in ("f1", "f2", "f3", "f4", "fitness", "walking_steps", "fell"):
        assert out[key].shape == (3,)
    expected = 2.0 * out["f1"] - 3.0 * out["f2"] - 5.0 * out["f3"] - 0.5 * out["f4"]
    torch.testing.assert_close(out["fitness"], expected)
    assert out["f4"][0].item() == pytest.approx(4.0)
    assert out["fitness"][1] < out["fitness"][0]   # more ΔXcom: lower fitness (-k2 f2)
    assert out["fitness"][2] > out["fitness"][0]   # more walking steps: higher (+k1 f1)
    only_f1 = F.fitness(td, k1=1.0, k2=0.0, k3=0.0, k4=0.0)
    torch.testing.assert_close(only_f1["fitness"], only_f1["f1"])


# -- EM-RL reward, Eqs. (11), (14) ----------------------------------------------------------------

def test_reward_is_exp_minus_k_abs_xcom_at_samples():
    td = make_td(B=2, T=26, dt=0.002)          # 13 rows per sample: rows 0 and 13
    dx = torch.linspace(-0.5, 0.5, 26)
    td["b4lc", "delta_xcom"][:] = dx[None, :, None]
    end_at(td, 1, 5)                           # robot 1: only sample row 0 is valid
    r, valid = F.xcom_rewards(td, k=3.0)
    torch.testing.assert_close(r[0], torch.exp(-3.0 * dx[[0, 13]].abs()))
    torch.testing.assert_close(r, reward_from_xcom(dx[[0, 13]].expand(2, 2), 3.0))
    assert valid.tolist() == [[True, True], [True, False]]
    R = F.xcom_return(td, k=3.0)
    torch.testing.assert_close(R, episode_return(r, valid, dim=1))
    assert R[1].item() == pytest.approx(math.exp(-3.0 * 0.5))


def test_return_per_step_is_the_mean_reward_times_the_walking_steps():
    """Eq. (11) per walking step: a robot that walks its steps in half the time earns the same,
    where the sum over 25 ms samples (Eq. (11)) pays it half; no step at all earns half a step."""
    td = make_td(B=2, T=520, dt=0.002)                       # 40 samples of 13 rows
    td["b4lc", "delta_xcom"][:] = 0.1
    td["next", "step_count"][:] = 10.0                       # both walk 10 steps ...
    end_at(td, 1, 259)                                       # ... robot 1 in half the time
    per_time, per_step = F.xcom_return(td, k=3.0), F.xcom_return_per_step(td, k=3.0)
    assert per_time[1].item() == pytest.approx(per_time[0].item() / 2, rel=1e-6)
    torch.testing.assert_close(per_step, torch.full((2,), 10 * math.exp(-0.3)))
    td["next", "step_count"][1] = 0.0                        # a fall before the first heel strike
    assert F.xcom_return_per_step(td, k=3.0)[1].item() == pytest.approx(0.5 * math.exp(-0.3))


# -- gait cycles and Table I -----------------------------------------------------------------------

def test_gait_cycles_from_phase_transitions():
    td = make_td(B=2, T=60)
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    set_heel_strikes(td, 1, 0, [10, 30, 50])
    end_at(td, 1, 35)                          # robot 1: the strike at 50 is after the fall
    cyc = F.gait_cycles(td)
    assert [c.tolist() for c in cyc[0]] == [[10, 30, 50], [20, 40]]
    assert [c.tolist() for c in cyc[1]] == [[10, 30], []]
    assert F.cycle_bounds(td)[0] == [(10, 30, 0), (20, 40, 1), (30, 50, 0)]


def test_per_cycle_torques_and_clipping():
    td = make_td(B=2, T=60, dt=0.025)          # every row a sample: cycle sum = Σ rows
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    t = torch.arange(60.0)
    td["action"][0, :, 4] = t                  # left ankle
    td["action"][0, :, 10] = -1.0              # right ankle: |.| counts
    td["action"][0, :, 2] = 2.0                # hips
    td["action"][0, :, 8] = -2.0
    td["action"][0, :, 0] = 1e6                # another joint: not counted
    ankle = F.ankle_torque_per_cycle(td)
    sums = [t[10:30].sum() + 20, t[20:40].sum() + 20, t[30:50].sum() + 20]
    assert ankle[0].item() == pytest.approx(sum(sums).item() / 3)
    assert math.isnan(ankle[1].item())         # no complete cycle
    assert F.hip_torque_per_cycle(td)[0].item() == pytest.approx(80.0)
    low, high = -torch.full((21,), 35.0), torch.full((21,), 35.0)
    clipped = F.ankle_torque_per_cycle(td, limits=(low, high))
    c = t.clamp(max=35.0)
    sums = [c[10:30].sum() + 20, c[20:40].sum() + 20, c[30:50].sum() + 20]
    assert clipped[0].item() == pytest.approx(sum(sums).item() / 3)
    t1 = F.table1(td)
    assert set(t1.keys()) == {"ankle_torque_per_cycle", "hip_torque_per_cycle",
                              "velocity_deviation_pct", "xcom_deviation_per_cycle"}


def test_xcom_deviation_per_cycle_at_25ms():
    td = make_td(B=1, T=60, dt=0.005)          # k = 5
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    td["b4lc", "delta_xcom"][:] = -0.01
    # 20-row cycles starting at rows 10 and 30 hold samples 10,15,20,25 / 30,35,40,45.
    assert F.xcom_deviation_per_cycle(td).item() == pytest.approx(0.04)


def test_velocity_deviation_first_10s_of_cyclic_walking():
    td = make_td(B=2, T=40, dt=0.5)            # 10 s = 20 rows
    td["next", "b4lc", "mode"][:, :4] = INITIATION
    td["com_vel"][:, 4:24, 0] = 1.0
    td["com_vel"][:, 24:, 0] = 5.0             # after the window: ignored
    end_at(td, 1, 9)                           # robot 1: rows 4..9 only
    td["com_vel"][1, 4:10, 0] = 1.5
    dev = F.velocity_deviation_pct(td, v_ref=1.2)
    assert dev.tolist() == pytest.approx([0.2 / 1.2 * 100, 0.3 / 1.2 * 100])
    td["next", "b4lc", "mode"][0] = INITIATION
    assert math.isnan(F.velocity_deviation_pct(td)[0].item())


def test_mean_speed_over_steps_5_to_30():
    td = make_td(B=2, T=40)
    steps = torch.arange(40.0)
    td["step_count"][:] = steps[None, :, None]
    td["com_vel"][..., 0] = steps              # speed = step count, to check the window
    assert F.mean_speed(td)[0].item() == pytest.approx(steps[5:30].mean().item())
    td["step_count"][1] = 3.0
    assert math.isnan(F.mean_speed(td)[1].item())


def test_normalised_cycle_resamples_onto_phase():
    td = make_td(B=2, T=60)
    set_heel_strikes(td, 0, 0, [10, 30, 50])
    set_heel_strikes(td, 0, 1, [20, 40])
    t = torch.arange(60.0)
    per_leg = torch.stack([t, -t], -1).expand(2, 60, 2)
    out = F.normalised_cycle(td, lambda _: per_leg, n_points=11, legs=(0,))
    assert out["phase"].tolist() == pytest.approx([10.0 * i for i in range(11)])
    assert out["cycles"][0].shape == (2, 11) and out["cycles"][1].shape == (0, 11)
    torch.testing.assert_close(out["cycles"][0][0], torch.linspace(10, 30, 11))
    torch.testing.assert_close(out["mean"][0], torch.linspace(20, 40, 11))
    torch.testing.assert_close(out["min"][0], torch.linspace(10, 30, 11))
    torch.testing.assert_close(out["max"][0], torch.linspace(30, 50, 11))
    assert torch.isnan(out["mean"][1]).all()
    both = F.normalised_cycle(td, lambda _: per_leg, n_points=11)   # leg 1 uses column 1
    assert both["cycles"][0].shape == (3, 11)
    torch.testing.assert_close(both["cycles"][0][1], -torch.linspace(20, 40, 11))
    scalar = F.normalised_cycle(td, ("b4lc", "delta_xcom"), n_points=5)
    assert scalar["pooled"]["mean"].shape == (5,)


# -- the env: keys and shapes, not walking quality ---------------------------------------------------

def test_run_episodes_smoke():
    from b4lc_torch.evaluation import EPISODE_KEYS, FALL_KEYS, SUMMARY_KEYS, run_episodes, summarise

    td = run_episodes("hand_tuned", task="walk", episodes=2, seed=3, steps=30, time_limit=0.4)
    B, T = td.batch_size
    assert B == 2 and 1 <= T <= 201
    mask = F.episode_mask(td)
    assert mask.shape == (2, T) and bool(F.episode_mask(td)[:, 0].all())
    terms = F.fitness(td)
    assert all(terms[k].shape == (2,) for k in ("f1", "f2", "f3", "f4", "fitness"))
    assert torch.isfinite(terms["fitness"]).all()
    assert F.xcom_return(td, k=5.0).shape == (2,)
    assert F.table1(td).batch_size == (2,)
    assert F.normalised_cycle(td, lambda x: F.joint_torques(x, F.ANKLE_COLUMNS))["mean"].shape == (2, 100)
    result = summarise(td, seed=3, steps=30)
    assert [e["seed"] for e in result["episodes"]] == [3, 4]
    assert all(tuple(e) == EPISODE_KEYS for e in result["episodes"])
    assert tuple(result["summary"]) == SUMMARY_KEYS + ("falls",) + tuple("fall_" + k for k in FALL_KEYS)
    assert result["summary"]["falls"] == 0 and result["summary"]["fall_end_peak_speed"] is None


def test_table1_comparison_means_stds_and_improvement():
    from b4lc_torch.evaluation import TABLE1_KEYS, table1_comparison

    def result(values):
        return {"episodes": [{k: v for k in TABLE1_KEYS} for v in values]}

    rows = table1_comparison(result([2.0, 4.0, None]), result([1.0, 2.0, 3.0]))
    for k in TABLE1_KEYS:
        assert rows["before"][k] == {"mean": 3.0, "std": 1.0, "n": 2}  # None: metric undefined
        assert rows["after"][k]["mean"] == 2.0 and rows["after"][k]["n"] == 3
        assert abs(rows["improvement"][k] - (-100.0 / 3)) < 1e-9


def test_fitness_keys_are_all_the_fitness_reads():
    """rollout_batch(keys=FITNESS_KEYS) keeps what fitness() and xcom_return() read: same values."""
    from b4lc_torch.control import load_controller
    from b4lc_torch.evaluation import rollout_batch

    policy = load_controller("hand_tuned")
    full = rollout_batch(policy, "walk", 2, 3, time_limit=1.2)
    kept = rollout_batch(policy, "walk", 2, 3, time_limit=1.2, keys=F.FITNESS_KEYS)
    assert set(kept.keys(True, True)) < set(full.keys(True, True))
    for key, value in F.fitness(full, 1.0, 1.0, 5.0, 0.2).items():
        assert torch.equal(value, F.fitness(kept, 1.0, 1.0, 5.0, 0.2)[key]), key
    assert torch.equal(F.xcom_return(full, 3.0), F.xcom_return(kept, 3.0))


def test_rollout_progress_bar_counts_the_robots_whose_episode_ended(capsys):
    """rollout_batch(progress=name) draws a bar of that name that ends at every robot; none without."""
    from b4lc_torch.control import load_controller
    from b4lc_torch.evaluation import rollout_batch

    policy = load_controller("hand_tuned")
    rollout_batch(policy, "walk", 2, 3, time_limit=0.2)
    assert "robot" not in capsys.readouterr().err
    rollout_batch(policy, "walk", 2, 3, time_limit=3.0, progress="robots 3-4")
    err = capsys.readouterr().err
    assert "robots 3-4" in err and "2/2" in err
    assert err.count("0/2") == 1, "redrawn while no robot ended (floods a log file)"


def test_gait_report_keys_give_the_whole_episode_summary():
    """rollout_batch(keys=FITNESS_KEYS + GAIT_REPORT_KEYS) gives the same per-episode summary and
    gait term as the whole rollout (the PSO's k7 reads only these)."""
    import math

    from b4lc_torch.control import load_controller
    from b4lc_torch.evaluation import episode_walk_violations, rollout_batch, summarise

    full = rollout_batch(load_controller("hand_tuned"), "walk", 2, 5, time_limit=7, step_limit=8)
    kept = full.select(*F.FITNESS_KEYS, *F.GAIT_REPORT_KEYS)
    for a, b in zip(summarise(full, steps=8)["episodes"], summarise(kept, steps=8)["episodes"]):
        assert a["steps"] == 8
        for k, v in a.items():
            assert v == b[k] or (isinstance(v, float) and math.isnan(v) and math.isnan(b[k])), k
    assert torch.equal(episode_walk_violations(full, steps=8), episode_walk_violations(kept, steps=8))
    assert set(kept.keys(True, True)) < set(full.keys(True, True))


def test_fall_diagnosis_reads_the_last_window_of_each_episode():
    td = make_td(B=2, T=200, dt=0.01)           # 1 s = 100 rows, 0.8 s = 80
    td["com_vel"][0, :, 0] = 1.0
    td["com_vel"][0, 5, 0] = 9.0                # before robot 0's last second: not seen
    td["com_vel"][0, 150, 0] = 2.5
    end_at(td, 1, 49)                           # robot 1: a 0.5 s episode
    td["com_vel"][1, :50, 0] = torch.linspace(1.0, 2.0, 50)
    td["com_vel"][1, 60, 0] = 7.0               # after robot 1's episode: not seen
    assert F.end_peak_speed(td).tolist() == pytest.approx([2.5, 2.0])
    force = torch.zeros(2, 200, 4)
    force[:, :, 2] = 500.0                      # right foot down throughout ...
    td["next", "b4lc", "phase"][:, :, 1] = LEG_SWING
    td["next", "foot_force"] = force            # ... while in leg swing
    assert F.end_swing_contact(td).tolist() == pytest.approx([0.8, 0.5])
    force[:, :, 2] = 20.0                       # below the 50 N threshold
    assert F.end_swing_contact(td).tolist() == [0.0, 0.0]
