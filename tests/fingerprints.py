"""Digests of short closed-loop rollouts, kept in ``tests/data/rollout_fingerprints.json``.

Each case rolls out a few robots of a shipped preset (eager controller, fixed seeds) and digests
every float the loop produces: joint torques, each unit's torque and activity, ΔXcom and the
next observations, bit for bit (SHA-256 of the float32 bytes), plus the per-episode metrics.
A restructured controller, rollout or metric has to reproduce them exactly.

    python tests/fingerprints.py      # rewrite the stored digests (only for a deliberate change)
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
STORE = ROOT / "tests" / "data" / "rollout_fingerprints.json"
SHIPPED_CFV = str(ROOT / "checkpoints" / "cfv_rough.pt")

#: name -> (preset, cfv, task, seed, robots, seconds, env kwargs, motor_params or None)
CASES = {
    "hand_tuned_walk": ("hand_tuned", "off", "walk", 0, 2, 3.0, {}, None),
    "hand_tuned_pi_walk": ("hand_tuned", "pi", "walk", 5, 2, 3.0, {}, None),
    "optimized_walk": ("optimized", None, "walk", 100, 2, 3.0, {}, None),
    "hand_tuned_rough9cm_shipped_cfv": ("hand_tuned", SHIPPED_CFV, "rough", 53000, 2, 4.0,
                                        {"max_height": 0.09}, None),
    "hand_tuned_motor_params": ("hand_tuned", "off", "walk", 7, 2, 3.0, {},
                                [[0.05, 0.25, 0.5, 0.0, 0.2, 0.2], [0.1, 0.3, 0.3, 0.02, 0.25, 0.15]]),
}


def digest(t: torch.Tensor) -> str:
    return hashlib.sha256(t.detach().to(torch.float32).contiguous().numpy().tobytes()).hexdigest()[:16]


def rollout_digests(td) -> dict:
    """Digest of every float leaf of a ``[B, T]`` rollout, keyed by its dotted name."""
    out = {}
    for key in sorted(td.keys(include_nested=True, leaves_only=True), key=str):
        value = td.get(key)
        if value.is_floating_point():
            out[".".join(key) if isinstance(key, tuple) else key] = digest(value)
    return out


def fingerprint(name: str) -> dict:
    from b4lc_torch.control import load_controller
    from b4lc_torch.metrics.summary import summarise
    from b4lc_torch.rollout import rollout_batch

    preset, cfv, task, seed, robots, seconds, env_kwargs, params = CASES[name]
    policy = load_controller(preset, cfv=cfv)
    inputs = None
    if params is not None:
        inputs = {("b4lc", "motor_params"): torch.tensor(params, dtype=torch.float32)}
    kwargs = dict(env_kwargs, step_limit=30)
    td = rollout_batch(policy, task, robots, seed, time_limit=seconds, inputs=inputs, **kwargs)
    metrics = summarise(td, seed=seed, steps=30, v_ref=policy.v_ref)["episodes"]
    return {"rollout": rollout_digests(td), "episodes": metrics}


def reflex_env_fingerprint(decisions: int = 40) -> dict:
    """Digests of the CFV reflex env's observations and rewards under a fixed action sequence."""
    from b4lc_torch.envs.reflex import make_reflex_env

    env = make_reflex_env("rough", num_envs=2, seed=53000, controller="hand_tuned", max_height=0.09)
    td, rows = env.reset(), []
    for k in range(decisions):
        action = torch.tensor([[10.0, -5.0], [-8.0, 12.0]]) * ((k % 7) - 3) / 3
        td = env.step(td.clone().set("action", action)).get("next")
        rows.append(td.clone())
    env.close()
    return {"rollout": rollout_digests(torch.stack(rows, 1)), "episodes": []}


def main() -> None:
    with torch.no_grad():
        store = {name: fingerprint(name) for name in CASES}
        store["reflex_env_rough9cm"] = reflex_env_fingerprint()
    STORE.parent.mkdir(parents=True, exist_ok=True)
    STORE.write_text(json.dumps(store, indent=1, sort_keys=True) + "\n")
    print(f"wrote {STORE}: {len(store)} cases", file=sys.stderr)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
