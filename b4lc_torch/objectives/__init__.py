"""Learning objectives of B4LC (EM-based RL for the reflexes)."""

from b4lc_torch.objectives.emrl import (
    CONTROL_DT,
    EMRLLoss,
    episode_return,
    reward_from_xcom,
)

__all__ = ["CONTROL_DT", "EMRLLoss", "episode_return", "reward_from_xcom"]
