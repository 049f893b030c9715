"""Learning objectives of B4LC (EM-based RL for the reflexes)."""

from b4lc_torch.objectives.emrl import EMRLLoss

__all__ = ["EMRLLoss"]
