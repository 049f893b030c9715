"""dm_control suite-style domains of b4lc_torch: ``suites.load("biped", "walk")``."""
from __future__ import annotations

import os

# Headless by default: dm_control picks its OpenGL backend at import time.
os.environ.setdefault("MUJOCO_GL", "egl")

from suites import biped  # noqa: E402

_DOMAINS = {"biped": biped}


def load(domain_name: str, task_name: str, task_kwargs: dict | None = None,
         environment_kwargs: dict | None = None, visualize_reward: bool = False):
    """Returns the ``dm_control.rl.control.Environment`` of ``domain_name``/``task_name``.

    ``task_kwargs`` go to the task function (``random`` seeds the task's RNG, as in dm_control).
    """
    del visualize_reward  # accepted for dm_control.suite.load compatibility
    if domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; available: {sorted(_DOMAINS)}")
    tasks = _DOMAINS[domain_name].SUITE
    if task_name not in tasks:
        raise ValueError(f"unknown task {task_name!r} of domain {domain_name!r}; "
                         f"available: {sorted(tasks)}")
    kwargs = dict(task_kwargs or {})
    if environment_kwargs is not None:
        kwargs["environment_kwargs"] = environment_kwargs
    return tasks[task_name](**kwargs)
