"""Constants of the paper that more than one layer of the package reads, each defined once.

The robot's own constants live with its model, below the package: the reference speed
``V_REF`` in :mod:`suites.biped`, the joints of a leg (``HIP_X`` ... ``ANKLE_X``,
:func:`~suites.readings.leg_columns`) in :mod:`suites.readings`.
"""

__all__ = ["CFV_PERIOD"]

#: The paper's time step of 25 ms: the CFV reflex's period (a new CFV action every 25 ms,
#: Sec. IV-C), and the samples ``i`` and ``t`` over which the fitness (Eqs. (7)-(8), Sec. III-C),
#: the EM-RL return (Eq. (11)) and Table I sum (:func:`b4lc_torch.metrics.episode.sample_mask`).
CFV_PERIOD: float = 0.025
