"""Each B4LC reflex unit of :mod:`b4lc_torch.control.reflexes` on hand-made inputs, and the
preset check that names a missing or misspelt key when the controller is built."""
import pytest
import torch

from b4lc_torch.control import B4LC, load_config
from b4lc_torch.control import reflexes as R

T, F = torch.tensor([[True, False]]), torch.tensor([[False, True]])  # leg 0 / leg 1 flags


def config():
    return load_config("hand_tuned")


def test_swing_hip_ahs_and_guide_in_leg_swing_lock_hip_in_heel_strike():
    fp = dict(config()["foot_placement"], kp=200.0, kd=20.0, kp_swing=50.0, kd_swing=5.0, clearance_angle=0.0,
              retraction=None)
    target, thigh, rate = torch.tensor([[-0.3]]), torch.tensor([[0.1, -0.25]]), torch.tensor([[1.0, -2.0]])
    ahs = torch.tensor([[-40.0, -40.0]])
    hip, lh = R.swing_hip(T, F, ahs, target, thigh, rate, fp)
    # leg 0 swings: AHS + 50 (-0.3 - 0.1) - 5 * 1; leg 1 in heel strike: Lock Hip 200 (-0.05) + 40
    assert hip[0, 0].item() == pytest.approx(-40 - 20 - 5)
    assert hip[0, 1].item() == pytest.approx(200 * -0.05 + 20 * 2.0)
    assert lh[0, 0].item() == 0.0 and lh[0, 1].item() == pytest.approx(hip[0, 1].item())
    stance = torch.tensor([[False, False]])
    assert (R.swing_hip(stance, stance, ahs, target, thigh, rate, fp)[0] == 0).all()
    # The clearance angle flexes the guidance target at least that far.
    fp["clearance_angle"] = 0.5
    hip, _ = R.swing_hip(T, F, ahs * 0, target, thigh, rate * 0, fp)
    assert hip[0, 0].item() == pytest.approx(50 * (-0.5 - 0.1))


def test_lock_hip_retraction_draws_the_target_back_during_heel_strike():
    fp = dict(config()["foot_placement"], kp=200.0, kd=0.0, retraction=10.0)
    target, thigh, rate = torch.tensor([[-0.3]]), torch.full((1, 2), -0.3), torch.zeros(1, 2)
    hs = torch.tensor([[True, True]])
    # 0 s and 0.02 s into heel strike: target -0.3, then 0.2 rad further back (thigh angle > 0 behind).
    hip, lh = R.swing_hip(~hs, hs, torch.zeros(1, 2), target, thigh, rate, fp, torch.tensor([[0.0, 0.02]]))
    assert lh[0].tolist() == pytest.approx([0.0, 200 * 0.2])
    fp["retraction"] = None  # off: Lock Hip holds the target whatever the time
    assert (R.swing_hip(~hs, hs, torch.zeros(1, 2), target, thigh, rate, fp, torch.tensor([[0.0, 0.02]]))[1] == 0).all()


def test_foot_placement_target_simbicon_law_and_its_cap():
    offset, velocity = torch.tensor([[0.1], [0.0]]), torch.tensor([[1.2], [2.2]])
    # theta = 0.1 + 0.5 * d + 0.3 * v, returned with the thigh sign (forward negative)
    free = R.foot_placement_target(0.1, 0.5, 0.3, offset, velocity)
    assert free[:, 0].tolist() == pytest.approx([-(0.1 + 0.05 + 0.36), -(0.1 + 0.66)])
    # max_angle caps the fast robot's placement only; a per-robot [B, 1] cap works the same
    for cap in (0.6, torch.tensor([[0.6], [0.6]])):
        capped = R.foot_placement_target(0.1, 0.5, 0.3, offset, velocity, cap)
        assert capped[:, 0].tolist() == pytest.approx([-0.51, -0.6])


def test_lateral_foot_placement_targets_xcom_plus_offset():
    fp = dict(config()["foot_placement"], kp_lat=100.0, kd_lat=10.0, lat_offset=0.1, lat_c_v=0.0)
    side = torch.tensor([1.0, -1.0])
    feet, vel = torch.tensor([[0.05, -0.05]]), torch.zeros(1, 2)
    tau = R.lateral_foot_placement(torch.tensor([[True, True]]), torch.tensor([[0.02]]), side,
                                   torch.zeros(1, 1), feet, vel, fp)
    assert tau[0].tolist() == pytest.approx([100 * (0.12 - 0.05), 100 * (-0.08 + 0.05)])
    assert (R.lateral_foot_placement(torch.tensor([[False, False]]), torch.tensor([[0.02]]), side,
                                     torch.zeros(1, 1), feet, vel, fp) == 0).all()


def knee_gains(**kw):
    kn = dict(config()["knee"], kp_swing=100.0, kd_swing=0.0, kp_extend=200.0, kd_extend=0.0, kp_stance=500.0,
              kd_stance=0.0, kp_propel=50.0, swing_angle=1.0, landing_angle=0.0, acceptance_angle=0.2,
              stance_angle=0.05, propel_angle=0.4, extend_after=0.2, extend_ramp=0.1)
    kn.update(kw)
    return kn


def test_knee_targets_per_phase():
    kn = knee_gains()
    z = torch.zeros(1, 2)
    no = torch.tensor([[False, False]])
    wa, pr = torch.tensor([[True, False]]), torch.tensor([[False, True]])
    tau = R.knee_reflex(wa, pr, no, no, z, z, z, kn)
    assert tau[0].tolist() == pytest.approx([500 * 0.2, 50 * 0.4])
    # Leg swing: flexed before extend_after, half-way at extend_after + ramp / 2; heel strike: landing angle.
    ls, hs = torch.tensor([[True, True]]), torch.tensor([[False, False]])
    clock = torch.tensor([[0.1, 0.25]])
    tau = R.knee_reflex(no, no, ls, hs, clock, z, z, kn)
    assert tau[0].tolist() == pytest.approx([100 * 1.0, 100 * 0.5])
    tau = R.knee_reflex(no, no, no, torch.tensor([[True, True]]), clock, z, z, kn)
    assert tau[0].tolist() == pytest.approx([0.0, 0.0])


def test_knee_swing_flexion_grows_with_the_incline_either_way():
    kn = knee_gains(c_ground=3.0)
    ls, no = torch.tensor([[True, True]]), torch.tensor([[False, False]])
    args = (no, no, ls, no, torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 2), kn)
    # Early swing (before extend_after): kp_swing * (swing_angle + 3 |ground|); flat: swing_angle.
    assert R.knee_reflex(*args)[0].tolist() == pytest.approx([100.0, 100.0])
    up = R.knee_reflex(*args, torch.tensor([[-0.1]]))
    down = R.knee_reflex(*args, torch.tensor([[0.1]]))
    assert up[0].tolist() == pytest.approx([130.0, 130.0]) and down[0].tolist() == pytest.approx([130.0, 130.0])


STANCE_REFERENCES = ("stance_angle", "propel_angle", "kp_propel")  # optional ankle keys


def plain_ankle(**values):
    """The preset's ankle section without the per-phase stance references: every stance phase
    springs about 0 with ``kp_stance``."""
    return dict({k: v for k, v in config()["ankle"].items() if k not in STANCE_REFERENCES}, **values)


def test_ankle_swing_foot_pitch_and_stance_compliance():
    an = plain_ankle(kp_swing=80.0, kd_swing=0.0, kp_stance=200.0, kd_stance=10.0, swing_foot_pitch=-0.1)
    pitch, ankle, rate = torch.tensor([[0.1, 0.0]]), torch.tensor([[0.0, 0.2]]), torch.tensor([[0.0, 1.0]])
    tau = R.ankle_reflex(T, F, F, pitch, torch.zeros(1, 2), ankle, rate, an)
    assert tau[0].tolist() == pytest.approx([80 * -0.2, -200 * 0.2 - 10 * 1.0])
    roll = R.foot_roll(torch.tensor([[0.1, 0.0]]), torch.zeros(1, 2), torch.tensor([[0.0, -0.05]]),
                       torch.zeros(1, 2), dict(an, kp_roll=40.0, kd_roll=0.0))
    assert roll[0].tolist() == pytest.approx([-4.0, 2.0])


def test_stance_ankle_reference_per_walking_phase():
    """Stabilization springs about ``stance_angle`` (dorsi-flexed), propulsion about
    ``propel_angle`` with ``kp_propel``; weight acceptance about the upright shank (0)."""
    an = dict(config()["ankle"], kp_stance=200.0, kd_stance=0.0, stance_angle=-0.1, propel_angle=0.3,
              kp_propel=50.0)
    ankle = torch.tensor([[-0.2, 0.1]])
    no = torch.zeros(1, 2, dtype=torch.bool)
    args = (torch.zeros(1, 2), torch.zeros(1, 2), ankle, torch.zeros(1, 2), an)
    assert R.ankle_reflex(no, no, no, *args)[0].tolist() == pytest.approx([200 * 0.2, 200 * -0.1])
    assert R.ankle_reflex(no, ~no, no, *args)[0].tolist() == pytest.approx([200 * 0.1, 200 * -0.2])
    assert R.ankle_reflex(no, no, ~no, *args)[0].tolist() == pytest.approx([50 * 0.5, 50 * 0.2])
    # Without the optional keys every stance phase springs about 0 with kp_stance.
    plain = {k: v for k, v in an.items() if k not in STANCE_REFERENCES}
    args = args[:-1] + (plain,)
    for st, pr in ((no, no), (~no, no), (no, ~no)):
        assert R.ankle_reflex(no, st, pr, *args)[0].tolist() == pytest.approx([200 * 0.2, 200 * -0.1])


def test_standing_balance_moves_the_xcom_to_its_targets():
    an = dict(config()["ankle"], standing_gain=1000.0, lateral_gain=2000.0, standing_offset=-0.05,
              initiation_lean=0.08, weight_shift=0.5)
    feet_f, feet_l = torch.tensor([[0.1, 0.1]]), torch.tensor([[0.1, -0.1]])
    stance_leg = torch.tensor([1.0, 0.0])                   # the left leg stands in initiation
    xf, xl = torch.tensor([[0.1]]), torch.tensor([[0.0]])
    y, x = R.standing_balance(torch.ones(1, 1), torch.zeros(1, 1), feet_f, feet_l, xf, xl, stance_leg, an)
    assert y[0].tolist() == pytest.approx([0.5 * 1000 * 0.05]) and x[0].tolist() == pytest.approx([0.0])
    y, x = R.standing_balance(torch.ones(1, 1), torch.ones(1, 1), feet_f, feet_l, xf, xl, stance_leg, an)
    assert y[0, 0].item() == pytest.approx(0.5 * 1000 * (0.1 - 0.13))
    # Target a quarter of the way to the left foot (0.5 + 0.5 * 0.5): y = 0.05.
    assert x[0, 0].item() == pytest.approx(-0.5 * 2000 * 0.05)
    y, x = R.standing_balance(torch.zeros(1, 1), torch.ones(1, 1), feet_f, feet_l, xf, xl, stance_leg, an)
    assert (y == 0).all() and (x == 0).all()


def test_hold_control_pd_about_the_posture():
    ho = dict(config()["holds"], kp_abdomen=400.0, kd_abdomen=40.0, kp_arm=40.0, kd_arm=4.0)
    rest, rate = torch.full((1, 9), 0.1), torch.ones(1, 9)
    tau = R.hold_control(rest, rate, ho)
    assert tau[0, :3].tolist() == pytest.approx([-80.0] * 3) and tau[0, 3:].tolist() == pytest.approx([-8.0] * 6)


@pytest.mark.parametrize("edit,message", [
    (lambda c: c["knee"].update(extnd_after=0.1), "unknown key knee.extnd_after"),
    (lambda c: c["ankle"].pop("kp_roll"), "missing key ankle.kp_roll"),
    (lambda c: c.update(kneee={}), "unknown key kneee"),
    (lambda c: c.update(posture=[1, 2]), "section 'posture' must be a mapping"),
])
def test_preset_typos_are_errors_when_the_controller_is_built(edit, message):
    c = config()
    edit(c)
    with pytest.raises(ValueError, match=message):
        B4LC(c)


def test_ablate_zeroes_the_motor_pattern_amplitude_only():
    from b4lc_torch.control import load_controller
    from b4lc_torch.control.presets import ABLATIONS, ablate

    base = config()
    off = ablate(base, ["leg_propel", "active_hip_swing"])
    params = off["motor_patterns"]["params"]
    assert params[ABLATIONS["leg_propel"]] == 0.0 and params[ABLATIONS["active_hip_swing"]] == 0.0
    keep = [i for i in range(6) if i not in ABLATIONS.values()]
    assert [params[i] for i in keep] == [float(base["motor_patterns"]["params"][i]) for i in keep]
    assert base["motor_patterns"]["params"] == load_config("hand_tuned")["motor_patterns"]["params"]
    assert load_controller("hand_tuned", ablate_units=["leg_propel"]).motor_patterns.params[2] == 0.0
    with pytest.raises(ValueError, match="unknown motor pattern 'knee'"):
        ablate(base, ["knee"])


def test_pi_cfv_clamps_dorsi_flexion_at_max_torque_and_plantar_flexion_at_max_brake():
    from b4lc_torch.control.reflexes.cfv import PICFV, make_cfv

    error = torch.tensor([[1.0], [-1.0], [0.1]])  # too fast, too slow, a little too fast
    state, integral = torch.zeros(3, 2, 3), torch.zeros(3, 1)
    symmetric = PICFV(kp=100.0, ki=0.0, max_torque=60.0)(state, error, integral)
    assert torch.equal(symmetric, torch.tensor([[60.0, 60.0], [-60.0, -60.0], [10.0, 10.0]]))
    cfg = load_config("hand_tuned")
    cfg["cfv"].update(kp=100.0, ki=0.0, max_torque=60.0, max_brake=0.0)
    one_sided = make_cfv(cfg, "pi")(state, error, integral)  # the preset key reaches the reflex
    assert torch.equal(one_sided, torch.tensor([[0.0, 0.0], [-60.0, -60.0], [0.0, 0.0]]))
