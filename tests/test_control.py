"""Tests of the B4LC control hierarchy: motor patterns (Eq. (1)), walking phases, locomotion
modes, the controller module (batching, keys) and a short closed-loop rollout in the env."""

import math

import pytest
import torch
import yaml
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from b4lc_torch.control import B4LC, STATE, UNITS, MotorPatterns, load_config, load_controller, sigmoid_pattern
from b4lc_torch.control import modes as M
from b4lc_torch.control.modes import LocomotionModes
from b4lc_torch.control.phases import (HEEL_STRIKE, LEG_SWING, PROPULSION, STABILIZATION,
                                       WEIGHT_ACCEPTANCE, WalkingPhases)
from b4lc_torch.control.presets import write_preset
from b4lc_torch.envs.batched import make_env

WA, PR, ST, LS, HS = WEIGHT_ACCEPTANCE, PROPULSION, STABILIZATION, LEG_SWING, HEEL_STRIKE
DT = 0.002


def T(x, dtype=torch.float32):
    return torch.as_tensor(x, dtype=dtype)


# -- Eq. (1) --------------------------------------------------------------------------------------

def _eq1(t, A, T1, T2, T3):
    """The paper's Eq. (1), literally, for python floats."""
    if 0 <= t < T1:
        s = 0.5 + 0.5 * math.sin(math.pi * (t / T1 - 0.5))
    elif T1 <= t < T2:
        s = 1.0
    elif T2 <= t < T3:
        s = 0.5 - 0.5 * math.sin(math.pi * ((t - T2) / (T3 - T2) - 0.5))
    else:
        s = 0.0
    return A * s


A0, T10, T20, T30 = 2.0, 0.1, 0.3, 0.5


def _sp(t, A=A0, T1=T10, T2=T20, T3=T30):
    return sigmoid_pattern(T(t), T(A), T(T1), T(T2), T3)


def test_sigmoid_boundary_values():
    assert _sp(0.0).item() == pytest.approx(0.0, abs=1e-6)
    assert _sp(T10).item() == pytest.approx(A0, abs=1e-6)
    assert _sp(T20).item() == pytest.approx(A0, abs=1e-6)
    plateau = _sp(torch.linspace(T10, T20, 21))
    torch.testing.assert_close(plateau, torch.full((21,), A0))
    assert _sp(T30).item() == 0.0
    assert (_sp([T30 + 1e-4, 0.7, 10.0]) == 0).all()
    assert (_sp([-1e-4, -0.1, -5.0]) == 0).all()
    # tensor T3 works too
    assert _sp(0.2, T3=T(T30)).item() == pytest.approx(A0, abs=1e-6)


def test_sigmoid_midpoints_and_matches_eq1():
    assert _sp(T10 / 2).item() == pytest.approx(A0 / 2, abs=1e-5)
    assert _sp((T20 + T30) / 2).item() == pytest.approx(A0 / 2, abs=1e-5)
    ts = torch.linspace(-0.1, 0.6, 701, dtype=torch.float64)
    out = sigmoid_pattern(ts, T(A0, torch.float64), T(T10, torch.float64), T(T20, torch.float64), T30)
    ref = torch.tensor([_eq1(t, A0, T10, T20, T30) for t in ts.tolist()], dtype=torch.float64)
    torch.testing.assert_close(out, ref, atol=1e-9, rtol=0)


def test_sigmoid_monotone_rise_and_fall():
    rise = _sp(torch.linspace(0, T10, 101))
    d = rise.diff()
    assert (d[1:-1] > 0).all() and (d >= 0).all()
    fall = _sp(torch.linspace(T20, T30 - 1e-4, 101))
    d = fall.diff()
    assert (d[1:-1] < 0).all() and (d <= 0).all()
    assert (rise >= 0).all() and (rise <= A0 + 1e-6).all()
    assert (fall >= 0).all() and (fall <= A0 + 1e-6).all()


def test_sigmoid_broadcast_per_robot():
    B = 4
    A = T([[1.0], [-2.0], [5.0], [0.5]])
    T1 = T([[0.05], [0.1], [0.0], [0.2]])
    T2 = T([[0.2], [0.15], [0.3], [0.4]])
    T3 = T([[0.3], [0.25], [0.5], [0.45]])
    t = T([[0.0, 0.025], [0.1, 0.2], [0.0, 0.4], [0.3, 0.6]])
    out = sigmoid_pattern(t, A, T1, T2, T3)
    assert out.shape == (B, 2)
    for b in range(B):
        for leg in range(2):
            assert out[b, leg].item() == pytest.approx(
                _eq1(t[b, leg].item(), A[b, 0].item(), T1[b, 0].item(), T2[b, 0].item(),
                     T3[b, 0].item()), abs=1e-5), (b, leg)


def test_sigmoid_edges_T1_zero_and_T2_eq_T3():
    # T1 = 0: immediate step to A, no NaN
    out = _sp([0.0, 1e-5, 0.15, 0.3], T1=0.0)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out, torch.full((4,), A0))
    # T2 = T3: step down
    out = _sp([0.2, T30 - 1e-4, T30], T2=T30)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out, T([A0, A0, 0.0]))


# -- MotorPatterns ---------------------------------------------------------------------------------

DEFAULT = [0.3, 0.7, 0.5, 0.2, 0.5, 0.2]


def _mp():
    return MotorPatterns(DEFAULT, lp_duration=0.25, ahs_duration=0.35, lp_max_torque=200.0,
                         ahs_max_torque=300.0)


def test_motor_patterns_signs_amplitudes_durations():
    mp = _mp()
    lp, ahs = mp(T([[0.125, -1.0]]), T([[-1.0, 0.1]]))  # plateau times: 0.5*0.25, within [0.07, 0.175]
    assert lp.shape == ahs.shape == (1, 2)
    assert lp[0, 0].item() == pytest.approx(0.5 * 200.0, abs=1e-4)   # A fraction x max torque
    assert ahs[0, 1].item() == pytest.approx(-0.2 * 300.0, abs=1e-4)  # hip flexion: negative
    assert lp[0, 1].item() == 0.0 and ahs[0, 0].item() == 0.0         # not running
    ts = torch.linspace(1e-3, 0.249, 50)[:, None].expand(-1, 2)
    lp, _ = mp(ts, ts)
    assert (lp > 0).all()
    ts = torch.linspace(1e-3, 0.349, 50)[:, None].expand(-1, 2)
    _, ahs = mp(ts, ts)
    assert (ahs < 0).all()
    # durations: LP ends at its T3 = 0.25 s, AHS at 0.35 s
    lp, ahs = mp(T([[0.25, 0.3]]), T([[0.3, 0.35]]))
    assert (lp == 0).all()
    assert ahs[0, 0] < 0 and ahs[0, 1] == 0
    # matches Eq. (1) with T1, T2 = fractions of T3
    lp, ahs = mp(T([[0.03, 0.2]]), T([[0.03, 0.25]]))
    assert lp[0, 0].item() == pytest.approx(_eq1(0.03, 100.0, 0.075, 0.175, 0.25), abs=1e-3)
    assert lp[0, 1].item() == pytest.approx(_eq1(0.2, 100.0, 0.075, 0.175, 0.25), abs=1e-3)
    assert ahs[0, 0].item() == pytest.approx(-_eq1(0.03, 60.0, 0.07, 0.175, 0.35), abs=1e-3)
    assert ahs[0, 1].item() == pytest.approx(-_eq1(0.25, 60.0, 0.07, 0.175, 0.35), abs=1e-3)


def test_motor_patterns_per_robot_params_override():
    mp = _mp()
    other = [0.0, 0.9, 1.0, 0.4, 0.4, 1.0]
    params = T([DEFAULT, other, [0.6, 0.6, 0.0, 0.0, 0.7, 0.0]])
    t_lp = T([[0.01, 0.1]] * 3)
    t_ahs = T([[0.01, 0.2]] * 3)
    lp, ahs = mp(t_lp, t_ahs, params)
    lp_d, ahs_d = mp(t_lp[:1], t_ahs[:1])
    torch.testing.assert_close(lp[0:1], lp_d)
    torch.testing.assert_close(ahs[0:1], ahs_d)
    # robot 1: T_a1 = 0 -> full 200 N m at once; T_h1 = T_h2 = 0.4 -> t=0.2 is past 0.14 -> falling
    assert lp[1].tolist() == pytest.approx([200.0, 200.0], abs=1e-3)
    assert ahs[1, 0].item() == pytest.approx(-_eq1(0.01, 300.0, 0.14, 0.14, 0.35), abs=1e-3)
    assert ahs[1, 1].item() == pytest.approx(-_eq1(0.2, 300.0, 0.14, 0.14, 0.35), abs=1e-3)
    # robot 2: zero amplitudes
    assert (lp[2] == 0).all() and (ahs[2] == 0).all()
    assert not torch.allclose(lp[1], lp[0])


# -- Walking phases --------------------------------------------------------------------------------

PH = dict(propel_angle=0.25, max_propulsion=0.25, min_swing=0.15, lock_margin=0.05,
          landing_offset=0.0, max_swing=0.6, swing_duration=0.35)


def _step(phase, phase_time=(0.05, 0.05), leg_clock=(0.05, 0.05), contact=(True, True),
          thigh=(0.0, 0.0), target=-0.2, foot_ahead=(0.0, 0.0), **settings):
    """One WalkingPhases step for a single robot, events given per leg."""
    wp = WalkingPhases(**PH, **settings)
    out = wp(T([phase], torch.int64), T([phase_time]), T([leg_clock]), T([contact], torch.bool),
             T([thigh]), T([[target]]), T([foot_ahead]))
    assert out.dtype == torch.int64 and out.shape == (1, 2)
    return out[0].tolist()


def test_weight_acceptance_to_stabilization_when_other_swings():
    assert _step([WA, LS]) == [ST, LS]
    assert _step([LS, WA]) == [LS, ST]
    for other in (WA, PR, ST, HS):
        assert _step([WA, other], contact=(True, False))[0] == WA, other


def test_stabilization_to_propulsion():
    # the other leg's heel strike ends its swing: [ST, HS] -> [ST, WA] -> [PR, WA]
    struck = _step([ST, HS], leg_clock=(0.3, 0.3), foot_ahead=(-0.1, 0.2))
    assert struck == [ST, WA]
    assert _step(struck) == [PR, WA]
    # thigh far behind while the other leg prepares its heel strike
    assert _step([ST, HS], contact=(True, False), thigh=(0.3, -0.2))[0] == PR
    assert _step([ST, HS], contact=(True, False), thigh=(0.2, -0.2))[0] == ST
    # ... or still in leg swing (push-off in late single support), but not before the angle
    assert _step([ST, LS], contact=(True, False), thigh=(0.3, 0.0))[0] == PR
    assert _step([ST, LS], contact=(True, False), thigh=(0.2, 0.0))[0] == ST


def test_propulsion_to_leg_swing_on_lift_off_while_other_supports():
    assert _step([PR, WA], contact=(False, True)) == [LS, WA]
    assert _step([PR, ST], contact=(False, True)) == [LS, ST]
    assert _step([PR, WA], contact=(True, True)) == [PR, WA]
    # lift-off while the other leg does not support the body: stays in propulsion
    assert _step([PR, PR], contact=(False, True))[0] == PR
    assert _step([PR, HS], contact=(False, False), thigh=(0.0, 0.0))[0] == PR
    # safeguard: propulsion time limit
    assert _step([PR, WA], phase_time=(0.26, 0.0), contact=(True, True))[0] == LS
    assert _step([PR, WA], phase_time=(0.24, 0.0), contact=(True, True))[0] == PR
    # ... which waits until the other leg has supported the body for min_double_support s
    held = dict(phase_time=(0.26, 0.0), contact=(True, True), min_double_support=0.08)
    assert _step([PR, WA], leg_clock=(0.3, 0.07), **held)[0] == PR
    assert _step([PR, WA], leg_clock=(0.3, 0.09), **held)[0] == LS
    assert _step([PR, WA], leg_clock=(0.3, 0.0), **dict(held, contact=(False, True)))[0] == LS  # lift-off


def test_leg_swing_to_heel_strike():
    target = -0.2  # lock at thigh < target + margin = -0.15
    kw = dict(contact=(False, True), target=target)
    assert _step([LS, ST], leg_clock=(0.2, 0.2), thigh=(-0.16, 0.1), **kw)[0] == HS
    assert _step([LS, ST], leg_clock=(0.2, 0.2), thigh=(-0.14, 0.1), **kw)[0] == LS
    # not before min_swing, even at the target
    assert _step([LS, ST], leg_clock=(0.1, 0.2), thigh=(-0.3, 0.1), **kw)[0] == LS
    # timeout at swing_duration (the AHS T3), thigh still behind
    assert _step([LS, ST], phase_time=(0.36, 0.1), leg_clock=(0.36, 0.2), thigh=(0.1, 0.1), **kw)[0] == HS
    assert _step([LS, ST], phase_time=(0.34, 0.1), leg_clock=(0.34, 0.2), thigh=(0.1, 0.1), **kw)[0] == LS


def test_heel_strike_to_weight_acceptance_needs_foot_ahead():
    kw = dict(leg_clock=(0.3, 0.3), thigh=(-0.2, 0.1))
    assert _step([HS, ST], contact=(True, True), foot_ahead=(0.1, -0.1), **kw)[0] == WA
    # contact with the foot behind the CoM does not end the swing ...
    assert _step([HS, ST], contact=(True, True), foot_ahead=(-0.05, -0.1), **kw)[0] == HS
    # ... until max_swing has passed: then any contact is a heel strike
    assert _step([HS, ST], contact=(True, True), foot_ahead=(-0.05, -0.1), leg_clock=(0.61, 0.3),
                 thigh=(-0.2, 0.1))[0] == WA
    assert _step([LS, ST], contact=(True, True), foot_ahead=(-0.05, -0.1), leg_clock=(0.2, 0.3),
                 thigh=(0.0, 0.1))[0] == LS
    # a leg-swing foot landing ahead ends the swing directly
    assert _step([LS, ST], contact=(True, True), foot_ahead=(0.05, -0.1), leg_clock=(0.2, 0.3),
                 thigh=(0.0, 0.1))[0] == WA
    # no contact, or too early (before min_swing): still swinging
    assert _step([HS, ST], contact=(False, True), foot_ahead=(0.1, -0.1), **kw)[0] == HS
    assert _step([HS, ST], contact=(True, True), foot_ahead=(0.1, -0.1), leg_clock=(0.1, 0.3),
                 thigh=(-0.2, 0.1))[0] == HS


def test_full_cycle_of_one_leg_batched_and_mirrored():
    """Leg 0 through WA -> ST -> PR -> LS -> HS -> WA; robot 1 is the mirror image."""
    wp = WalkingPhases(**PH)
    # events per step: (phase_time, leg_clock, contact, thigh, foot_ahead), target -0.2
    script = [
        ((0.0, 0.2), (0.1, 0.2), (True, False), (0.0, 0.0), (0.0, 0.1)),    # other swings -> ST
        ((0.0, 0.2), (0.1, 0.2), (True, False), (0.1, -0.16), (0.0, 0.1)),  # other at target -> HS
        ((0.0, 0.0), (0.1, 0.3), (True, True), (0.15, -0.2), (-0.1, 0.2)),  # other lands -> WA
        ((0.1, 0.0), (0.2, 0.0), (True, True), (0.2, -0.2), (-0.2, 0.2)),   # -> PR
        ((0.0, 0.0), (0.0, 0.0), (True, True), (0.25, -0.1), (-0.2, 0.1)),  # pushing
        ((0.1, 0.1), (0.1, 0.1), (False, True), (0.3, 0.0), (-0.3, 0.0)),   # lift-off -> LS
        ((0.0, 0.1), (0.0, 0.1), (False, True), (0.3, 0.0), (-0.3, 0.0)),   # other -> ST
        ((0.1, 0.0), (0.1, 0.0), (False, True), (-0.16, 0.0), (0.0, 0.0)),  # before min_swing
        ((0.2, 0.0), (0.2, 0.1), (False, True), (-0.16, 0.0), (0.1, 0.0)),  # at target -> HS
        ((0.0, 0.1), (0.2, 0.1), (True, True), (-0.2, 0.0), (-0.05, 0.0)),  # scuff behind: stays
        ((0.0, 0.1), (0.3, 0.1), (True, True), (-0.2, 0.1), (0.15, -0.1)),  # lands ahead -> WA
    ]
    expected = [[ST, LS], [ST, HS], [ST, WA], [PR, WA], [PR, WA], [LS, WA], [LS, ST], [LS, ST],
                [HS, ST], [HS, ST], [WA, ST]]
    phase = T([[WA, LS], [LS, WA]], torch.int64)
    seen = [WA]
    for (pt, lc, con, th, fa), exp in zip(script, expected):
        ev = [T([x, x[::-1]]) for x in (pt, lc, th, fa)]
        contact = T([con, con[::-1]], torch.bool)
        phase = wp(phase, ev[0], ev[1], contact, ev[2], T([[-0.2], [-0.2]]), ev[3])
        assert phase[0].tolist() == exp
        assert phase[1].tolist() == exp[::-1]
        if phase[0, 0].item() != seen[-1]:
            seen.append(phase[0, 0].item())
    assert seen == [WA, ST, PR, LS, HS, WA]


# -- Locomotion modes ------------------------------------------------------------------------------

def _modes(mode, mode_time, phase, next_phase, first="right"):
    lm = LocomotionModes(standing_time=0.3, shift_time=0.6, first_swing_leg=first)
    m, p = lm(T([mode], torch.int64), T([mode_time]), T([phase], torch.int64),
              T([next_phase], torch.int64))
    return m.item(), p[0].tolist()


def test_standing_holds_weight_acceptance():
    assert _modes(M.STANDING, 0.1, [WA, WA], [ST, LS]) == (M.STANDING, [WA, WA])
    assert _modes(M.STANDING, 0.29, [WA, WA], [WA, WA]) == (M.STANDING, [WA, WA])
    # after standing_time: walking initiation (still both legs in weight acceptance)
    assert _modes(M.STANDING, 0.3, [WA, WA], [ST, LS]) == (M.INITIATION, [WA, WA])


def test_walking_initiation_weight_shift_then_first_swing():
    assert _modes(M.INITIATION, 0.0, [WA, WA], [LS, ST]) == (M.INITIATION, [WA, WA])
    assert _modes(M.INITIATION, 0.59, [WA, WA], [WA, WA]) == (M.INITIATION, [WA, WA])
    assert _modes(M.INITIATION, 0.6, [WA, WA], [WA, WA], "right") == (M.INITIATION, [ST, LS])
    assert _modes(M.INITIATION, 0.6, [WA, WA], [WA, WA], "left") == (M.INITIATION, [LS, ST])
    # once stepping, phases follow the SPG
    assert _modes(M.INITIATION, 0.8, [ST, LS], [ST, HS]) == (M.INITIATION, [ST, HS])


def test_cyclic_walking_after_first_heel_strike():
    assert _modes(M.INITIATION, 0.9, [ST, HS], [ST, WA]) == (M.CYCLIC_WALKING, [ST, WA])
    assert _modes(M.INITIATION, 0.9, [ST, LS], [ST, WA]) == (M.CYCLIC_WALKING, [ST, WA])
    # cyclic walking passes the SPG's phases through and stays
    assert _modes(M.CYCLIC_WALKING, 0.0, [PR, WA], [LS, WA]) == (M.CYCLIC_WALKING, [LS, WA])
    assert _modes(M.CYCLIC_WALKING, 5.0, [WA, WA], [WA, WA]) == (M.CYCLIC_WALKING, [WA, WA])


def test_modes_batched():
    lm = LocomotionModes(standing_time=0.3, shift_time=0.6, first_swing_leg="left")
    mode = T([M.STANDING, M.INITIATION, M.INITIATION, M.CYCLIC_WALKING], torch.int64)
    mt = T([0.5, 0.1, 0.7, 0.0])
    phase = T([[WA, WA], [WA, WA], [WA, WA], [PR, WA]], torch.int64)
    nxt = T([[ST, LS], [LS, ST], [WA, WA], [LS, WA]], torch.int64)
    m, p = lm(mode, mt, phase, nxt)
    assert m.tolist() == [M.INITIATION, M.INITIATION, M.INITIATION, M.CYCLIC_WALKING]
    assert p.tolist() == [[WA, WA], [WA, WA], [LS, ST], [LS, WA]]


def test_bad_first_swing_leg():
    with pytest.raises(ValueError, match="first_swing_leg"):
        LocomotionModes(0.3, 0.6, "middle")
    config = load_config("hand_tuned")
    config["modes"]["first_swing_leg"] = "both"
    with pytest.raises(ValueError):
        B4LC(config)


# -- Controller on real observations ---------------------------------------------------------------

@pytest.fixture(scope="module")
def pol():
    return load_controller("hand_tuned", cfv="pi")  # every unit active, the PI CFV included


@pytest.fixture(scope="module")
def batch4(pol):
    """Observations + controller state of 4 robots after a few closed-loop steps, with a varied
    synthetic controller state so that different branches run per robot."""
    env = TransformedEnv(make_env("walk", num_envs=4, seed=0), pol.make_primer())
    with torch.no_grad():
        r = env.rollout(10, pol, tensordict=env.reset(), break_when_any_done=False, auto_reset=False)
    env.close()
    td = step_mdp(r[:, -1], keep_other=False, exclude_action=True)
    td = td.exclude(("b4lc", "torque"), ("b4lc", "activity"), ("b4lc", "delta_xcom"),
                    ("b4lc", "lock_hip_torque"))
    s = td["b4lc"]
    s["mode"] = T([[M.STANDING], [M.INITIATION], [M.CYCLIC_WALKING], [M.CYCLIC_WALKING]], torch.int64)
    s["mode_time"] = T([[0.1], [0.6], [1.0], [2.0]])
    s["phase"] = T([[WA, WA], [WA, WA], [PR, ST], [HS, ST]], torch.int64)
    s["phase_time"] = T([[0.1, 0.1], [0.6, 0.6], [0.05, 0.1], [0.02, 0.3]])
    s["leg_clock"] = T([[0.1, 0.1], [0.6, 0.6], [0.3, 0.3], [0.25, 0.3]])
    s["cfv_integral"] = T([[0.0], [0.0], [0.1], [-0.2]])
    s["cfv_hold"] = T([[0.0, 0.0], [0.0, 0.0], [5.0, 5.0], [-3.0, -3.0]])
    s["cfv_clock"] = T([[0.0], [0.01], [0.024], [0.03]])
    return td


def _run(pol, td):
    with torch.no_grad():
        return pol(td.clone())


def test_controller_writes_documented_keys(pol, batch4):
    B = 4
    out = _run(pol, batch4)
    a = out["action"]
    assert a.shape == (B, 21) and a.dtype == torch.float32 and torch.isfinite(a).all()
    assert out["b4lc", "delta_xcom"].shape == (B, 1)
    assert torch.isfinite(out["b4lc", "delta_xcom"]).all()
    assert out["b4lc", "lock_hip_torque"].shape == (B, 2)
    for u in UNITS:
        tq, act = out["b4lc", "torque", u], out["b4lc", "activity", u]
        assert tq.shape[0] == B and act.shape[0] == B, u
        assert torch.isfinite(tq).all(), u
        assert act.dtype.is_floating_point and ((act >= 0) & (act <= 1)).all(), u
    for k, (shape, dtype) in STATE.items():
        v = out["next", "b4lc", k]
        assert v.shape == (B, *shape) and v.dtype == dtype, k
        assert torch.isfinite(v.float()).all(), k
    # consistency of diagnostics with the next state
    phase = out["next", "b4lc", "phase"]
    torch.testing.assert_close(out["b4lc", "activity", "leg_propel"], (phase == PR).float())
    torch.testing.assert_close(out["b4lc", "activity", "lock_hip"], (phase == HS).float())
    torch.testing.assert_close(out["b4lc", "lock_hip_torque"], out["b4lc", "torque", "lock_hip"])
    assert (out["b4lc", "lock_hip_torque"][phase != HS] == 0).all()
    assert (out["b4lc", "torque", "leg_propel"][phase != PR] == 0).all()
    assert (out["b4lc", "torque", "leg_propel"][phase == PR] > 0).all()  # robot 2 propels
    # the keys the module declares are all written
    for k in pol.out_keys:
        assert k in out.keys(True, True), k


def test_batch_independence_bitwise(pol, batch4):
    base = _run(pol, batch4)
    pert = batch4.clone()
    g = torch.Generator().manual_seed(0)
    for k in ("joint_pos", "joint_vel", "pelvis_rpy", "pelvis_angvel", "com", "com_vel", "xcom",
              "foot_pos", "foot_vel"):
        v = pert[k]
        v[2] += 0.05 * torch.randn(v.shape[1:], generator=g)
    pert["foot_force"][2] *= 0.0  # robot 2 loses contact
    pert["b4lc", "phase"][2] = T([ST, LS], torch.int64)
    pert["b4lc", "mode_time"][2] += 0.5
    pert["b4lc", "leg_clock"][2] += 0.1
    pert["b4lc", "cfv_integral"][2] += 0.3
    out = _run(pol, pert)
    keep = [0, 1, 3]
    assert torch.equal(out["action"][keep], base["action"][keep])
    for k in STATE:
        assert torch.equal(out["next", "b4lc", k][keep], base["next", "b4lc", k][keep]), k
    for k in ("delta_xcom", "lock_hip_torque"):
        assert torch.equal(out["b4lc", k][keep], base["b4lc", k][keep]), k
    for u in UNITS:
        assert torch.equal(out["b4lc", "torque", u][keep], base["b4lc", "torque", u][keep]), u
    assert not torch.allclose(out["action"][2], base["action"][2])
    assert not torch.equal(out["next", "b4lc", "phase"][2], base["next", "b4lc", "phase"][2])


def test_batch_equals_single_robot_runs(pol, batch4):
    full = _run(pol, batch4)
    for i in range(4):
        one = _run(pol, batch4[i:i + 1])
        torch.testing.assert_close(one["action"], full["action"][i:i + 1], rtol=1e-5, atol=1e-4)
        for k in STATE:
            torch.testing.assert_close(one["next", "b4lc", k], full["next", "b4lc", k][i:i + 1])
        torch.testing.assert_close(one["b4lc", "delta_xcom"], full["b4lc", "delta_xcom"][i:i + 1])


def test_per_robot_motor_params(pol, batch4):
    td = batch4.clone()
    params = T([DEFAULT] * 4)
    params[2, 2] = 1.0  # robot 2 (in propulsion): full-amplitude Leg Propel
    td["b4lc", "motor_params"] = params
    out = _run(pol, td)
    base = _run(pol, batch4)
    keep = [0, 1, 3]
    assert torch.equal(out["action"][keep], base["action"][keep])
    lp, lp0 = out["b4lc", "torque", "leg_propel"][2, 0], base["b4lc", "torque", "leg_propel"][2, 0]
    a_default = float(pol.motor_patterns.params[2])  # the preset's A_a
    assert lp0 > 0 and lp.item() == pytest.approx(lp0.item() / a_default, rel=1e-5)


# -- Closed loop in the env ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def closed_loop(pol):
    env = TransformedEnv(make_env("walk", num_envs=2, seed=0), pol.make_primer())
    with torch.no_grad():
        r = env.rollout(750, pol, tensordict=env.reset(), break_when_any_done=False, auto_reset=False)
    yield env, r
    env.close()


def test_closed_loop_first_step(pol, closed_loop):
    _, r = closed_loop
    assert r.batch_size == (2, 750)
    assert not r["next", "terminated"].any()
    assert (r["next", "pelvis_pos"][..., 2] > 0.8).all()
    assert torch.isfinite(r["action"]).all()
    mode = r["next", "b4lc", "mode"][..., 0]
    phase = r["next", "b4lc", "phase"]
    # state is carried: the root state of step t+1 is the next state of step t
    for k in STATE:
        assert torch.equal(r["b4lc", k][:, 1:], r["next", "b4lc", k][:, :-1]), k
    assert (r["b4lc", "mode"][:, 0] == M.STANDING).all()
    n_stand = round(pol.modes.standing_time / DT)
    n_shift = round(pol.modes.shift_time / DT)
    for i in range(2):
        assert (mode[i] >= M.INITIATION).any()
        first_init = int((mode[i] == M.INITIATION).nonzero()[0])
        assert abs(first_init - n_stand) <= 2
        stepping = (phase[i] != WA).any(-1)
        assert stepping.any()  # a step begins
        first = int(stepping.nonzero()[0])
        assert abs(first - (first_init + n_shift)) <= 2
        assert (phase[i, :first] == WA).all()
        # first_swing_leg: right -> [stabilization, leg swing]
        assert phase[i, first].tolist() == [ST, LS]


def test_partial_reset_keeps_other_robot(closed_loop):
    env, r = closed_loop
    td = step_mdp(r[:, -1])
    before = td["b4lc"].select(*STATE).clone()
    assert (before["mode_time"] > 0).all() and (before["mode"] > 0).all()
    t_before = td["time"].clone()
    td.set("_reset", torch.tensor([[True], [False]]))
    out = env.reset(td)
    for k in STATE:
        assert (out["b4lc", k][0] == 0).all(), k
        assert torch.equal(out["b4lc", k][1], before[k][1]), k
    assert out["time"][0].item() == 0.0
    assert out["time"][1].item() == pytest.approx(t_before[1].item())


# -- Presets ---------------------------------------------------------------------------------------

def test_unknown_preset_lists_available():
    with pytest.raises(ValueError, match="hand_tuned"):
        load_controller("no_such_preset")


def test_write_preset_replaces_inline_and_block_lists(tmp_path):
    """A value is rewritten in place, comments kept, whether the base file writes its list inline
    (a hand-written preset) or as a block of ``- item`` lines (a PyYAML dump)."""
    params = [0.1, 0.8, 0.9, 0.1, 0.6, 0.7]
    for flow in (True, False):
        base = tmp_path / f"base_{flow}.yaml"
        base.write_text("# a comment\n" + yaml.safe_dump(load_config("hand_tuned"), sort_keys=False,
                                                         default_flow_style=None if flow else False))
        out = write_preset(base, tmp_path / f"out_{flow}.yaml", {"motor_patterns.params": params})
        assert load_config(out)["motor_patterns"]["params"] == params
        assert out.read_text().count("\n") < base.read_text().count("\n") + 2 and "# a comment" in out.read_text()
    dumped = write_preset(load_config("hand_tuned"), tmp_path / "dumped.yaml")
    assert "params: [" in dumped.read_text() and load_config(dumped) == load_config("hand_tuned")


def test_preset_from_yaml_path(tmp_path):
    config = load_config("hand_tuned")
    config["modes"]["first_swing_leg"] = "left"
    config["motor_patterns"]["params"] = [0.1, 0.8, 0.9, 0.1, 0.6, 0.7]
    path = tmp_path / "custom.yaml"
    path.write_text(yaml.safe_dump(config))
    for p in (path, str(path)):
        pol = load_controller(p)
        assert pol.config["modes"]["first_swing_leg"] == "left"
        assert pol.modes.initial_phases.tolist() == [LS, ST]
        torch.testing.assert_close(pol.motor_patterns.params, T([0.1, 0.8, 0.9, 0.1, 0.6, 0.7]))
    assert load_controller("hand_tuned").modes.initial_phases.tolist() == [ST, LS]
    with pytest.raises(FileNotFoundError):
        load_controller(tmp_path / "missing.yaml")


def test_cfv_off_gives_no_cfv_torque(batch4):
    on, off = load_controller("hand_tuned", cfv="pi"), load_controller("hand_tuned", cfv="off")
    assert off.cfv is None and on.cfv is not None
    out_on, out_off = _run(on, batch4), _run(off, batch4)
    walking = [2, 3]
    assert (out_on["b4lc", "torque", "cfv"][walking] != 0).any()
    assert (out_off["b4lc", "torque", "cfv"] == 0).all()
    assert (out_off["b4lc", "activity", "cfv"] == 0).all()
    assert (out_off["next", "b4lc", "cfv_hold"] == 0).all()
    assert torch.isfinite(out_off["action"]).all()


def test_initiation_push_and_cfv_only_in_cyclic_walking(pol, batch4):
    """Walking initiation (robot 1) gets the initiation push and no CFV torque; cyclic walking
    (robots 2, 3) gets CFV and no push; standing (robot 0) gets neither."""
    out = _run(pol, batch4)
    push, cfv = out["b4lc", "torque", "initiation_push"], out["b4lc", "torque", "cfv"]
    torque = pol.config["ankle"]["initiation_torque"]
    assert push[1].sum().item() == pytest.approx(torque, rel=1e-5)  # shared by the feet on the ground
    assert (push[[0, 2, 3]] == 0).all() and (cfv[[0, 1]] == 0).all()
    assert (cfv[[2, 3]] != 0).any()
    assert out["b4lc", "activity", "initiation_push"][1].any()  # the legs on the ground
    assert not out["b4lc", "activity", "cfv"][1].any()


class _ConstantCFV(torch.nn.Module):
    """A CFV slot with further outputs: ankle torque 0, then ``swing`` per leg (foot-placement
    offset, then swing knee flexion if given)."""

    def __init__(self, *swing):
        super().__init__()
        self.swing = swing

    def forward(self, state, error, integral):
        zero = torch.zeros_like(state[..., 0])
        return torch.stack([zero, *(torch.full_like(zero, v) for v in self.swing)], -1)


def test_cfv_second_output_moves_the_swing_target_forward_in_cyclic_walking(batch4):
    """Robot 3 (cyclic walking, right leg in heel strike): a held placement offset of 0.1 rad
    moves its Lock Hip target 0.1 rad forward; a new CFV action is held only in cyclic walking
    (robot 1, walking initiation, keeps 0)."""
    cfg = load_config("hand_tuned")
    base = B4LC(cfg, cfv=_ConstantCFV(0.0))
    moved = B4LC(cfg, cfv=_ConstantCFV(0.1))
    td = batch4.clone()
    td["b4lc", "cfv_clock"][:] = 1.0                          # every robot is due a new action
    out = _run(moved, td)
    assert out["next", "b4lc", "cfv_place"][:, 0].tolist() == pytest.approx([0.0, 0.0, 0.1, 0.1])
    held = td.clone()
    held["b4lc", "cfv_place"][:] = 0.1
    lh0, lh1 = _run(base, td)["b4lc", "lock_hip_torque"], _run(moved, held)["b4lc", "lock_hip_torque"]
    kp = cfg["foot_placement"]["kp"]
    assert (lh0[3, 0] - lh1[3, 0]).item() == pytest.approx(kp * 0.1, rel=1e-4)  # target -0.1 rad: more flexion
    assert out["b4lc", "torque", "cfv"].abs().max().item() == 0.0


def _robot3_left_swing(batch4, key: str, value: float):
    """``batch4`` with robot 3's left leg in leg swing just after lift-off, and a copy of it that
    holds ``value`` in the CFV state ``key`` of robot 3."""
    swinging = batch4.clone()
    swinging["b4lc", "phase"][3, 0] = LS
    swinging["b4lc", "phase_time"][3, 0] = swinging["b4lc", "leg_clock"][3, 0] = 0.0
    held = swinging.clone()
    held["b4lc", key][3] = value
    return swinging, held


def test_cfv_third_output_flexes_the_swing_knee_in_cyclic_walking(batch4):
    """A third CFV output is held as ``cfv_clear`` in cyclic walking only (robots 2, 3) and adds
    that many rad to the swing knee's flexion target: robot 3's left leg, put into leg swing just
    after lift-off, flexes harder with 0.1 rad held; the other robots (0 held) are unchanged."""
    cfg = load_config("hand_tuned")
    td = batch4.clone()
    td["b4lc", "cfv_clock"][:] = 1.0
    out = _run(B4LC(cfg, cfv=_ConstantCFV(0.0, 0.1)), td)
    assert out["next", "b4lc", "cfv_clear"][:, 0].tolist() == pytest.approx([0.0, 0.0, 0.1, 0.1])
    assert out["next", "b4lc", "cfv_place"].abs().max().item() == 0.0
    swinging, held = _robot3_left_swing(batch4, "cfv_clear", 0.1)
    base = B4LC(cfg, cfv=_ConstantCFV(0.0, 0.0))
    knee0, knee1 = (_run(base, x)["b4lc", "torque", "knee"] for x in (swinging, held))
    assert (knee1[3, 0] - knee0[3, 0]).item() > 1.0  # N m towards more flexion
    torch.testing.assert_close(knee1[:3], knee0[:3])


def test_cfv_slot_with_more_outputs_than_the_controller_holds_is_an_error(batch4):
    td = batch4.clone()
    td["b4lc", "cfv_clock"][:] = 1.0
    with pytest.raises(ValueError, match="4 outputs per leg, at most 3"):
        _run(B4LC(load_config("hand_tuned"), cfv=_ConstantCFV(0.0, 0.0, 1.0)), td)


def test_compiled_controller_matches_eager(batch4):
    eager, compiled = load_controller("hand_tuned", cfv="pi"), load_controller("hand_tuned", cfv="pi", compile=True)
    a, b = _run(eager, batch4), _run(compiled, batch4)
    torch.testing.assert_close(b["action"], a["action"], rtol=1e-4, atol=1e-3)
    for k in STATE:
        assert torch.equal(b["next", "b4lc", k].to(a["next", "b4lc", k].dtype), a["next", "b4lc", k]) or \
            torch.allclose(b["next", "b4lc", k].float(), a["next", "b4lc", k].float(), atol=1e-5), k


def test_ground_pitch_from_the_soles_flat_on_the_ground(pol, batch4):
    from b4lc_torch.control.sensing import GROUND_TAU

    td = batch4.clone()
    q = td["joint_pos"]
    thigh = td["pelvis_rpy"][:, 1:2] + q[:, [2, 8]]
    q[:, [4, 10]] = -0.1 - thigh - q[:, [3, 9]]          # both soles at world pitch -0.1 (uphill)
    force = torch.full((4, 4), 200.0)
    force[3, 1] = force[3, 3] = 0.0                       # robot 3: both toes off: no estimate
    td["foot_force"] = force
    td["b4lc", "ground_pitch"] = torch.zeros(4, 1)
    out = _run(pol, td)
    g = out["next", "b4lc", "ground_pitch"][:, 0]
    assert g[:3].tolist() == pytest.approx([-0.1 * DT / GROUND_TAU] * 3, rel=1e-4)
    assert g[3].item() == 0.0
