"""Metrics of B4LC rollouts, computed once from the rollout tensordicts for the PSO fitness, the
EM-RL return, evaluation, Table I, the gait report and the figures.

* :mod:`~b4lc_torch.metrics.episode`: the per-step readings every metric shares (valid rows,
  walking steps, falls, 25 ms samples, forward speed, ΔXcom, joint torques, fall diagnosis) and
  the conventions of the rollout tensordict;
* :mod:`~b4lc_torch.metrics.cycles`: heel strikes and gait cycles;
* :mod:`~b4lc_torch.metrics.pso_fitness`: the PSO fitness, Eqs. (5)-(9);
* :mod:`~b4lc_torch.metrics.emrl_return`: the EM-RL reward of Eq. (14) and return of Eq. (11);
* :mod:`~b4lc_torch.metrics.table1`: the Table I metrics and the comparison of two controllers;
* :mod:`~b4lc_torch.metrics.gait`: the gait report and what counts as a walk;
* :mod:`~b4lc_torch.metrics.summary`: the per-episode rows of an evaluation and their means.

Nothing here imports the rollout loop, the trainers or the reports; text and CSV of these
metrics: :mod:`b4lc_torch.reports`.
"""
from b4lc_torch.metrics import cycles, emrl_return, episode, gait, pso_fitness, summary, table1

_MODULES = (episode, cycles, pso_fitness, emrl_return, table1, gait, summary)
# Every public name of the submodules, but the function ``table1`` (``metrics.table1`` stays the
# module; the function is ``metrics.table1.table1``).
__all__ = [name for module in _MODULES for name in module.__all__ if name != "table1"]
globals().update({name: getattr(module, name) for module in _MODULES for name in module.__all__
                  if name != "table1"})
