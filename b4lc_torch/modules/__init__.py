"""Neural modules of B4LC (reflex networks)."""

from b4lc_torch.modules.cfv import CFVNetwork, RBFBasis, make_cfv_module

__all__ = ["CFVNetwork", "RBFBasis", "make_cfv_module"]
