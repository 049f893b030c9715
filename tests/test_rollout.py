"""The closed loop of :mod:`b4lc_torch.rollout`."""


def test_rollout_progress_bar_counts_the_robots_whose_episode_ended(capsys):
    """rollout_batch(progress=name) draws a bar of that name that ends at every robot; none without."""
    from b4lc_torch.control import load_controller
    from b4lc_torch.rollout import rollout_batch

    policy = load_controller("hand_tuned")
    rollout_batch(policy, "walk", 2, 3, time_limit=0.2)
    assert "robot" not in capsys.readouterr().err
    rollout_batch(policy, "walk", 2, 3, time_limit=3.0, progress="robots 3-4")
    err = capsys.readouterr().err
    assert "robots 3-4" in err and "2/2" in err
    # Drawn at the start and once more after the first (compiling) step, for the ETA; never again
    # while no robot ended (a redraw every 0.1 s floods a log file).
    assert err.count("0/2") == 2, err
