"""Re-run the first updates of a shipped training run and compare its log, row by row, bit for bit.

    python scripts/reproduce_run.py checkpoints/cfv_rough.pt --experiment emrl_rough9cm --episodes 16

A trainer checkpoint holds its run's logs (``history``). The run starts again from its recipe
(``experiment=<name>``, the overlay in ``configs/experiment/``; a checkpoint that records its
experiment needs no ``--experiment``) and the checkpoint's seed, with only ``--episodes`` episodes (``trainer.episodes``) or
``--iterations`` iterations, in a temporary run folder; every row of its logs must equal the
shipped run's row of the same index, wall-clock columns aside. Exits 1 if any row differs.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
WALL_CLOCK = ("seconds",)


def compare(shipped: dict, fresh: dict) -> tuple[bool, list[str]]:
    """Whether every row of ``fresh``'s log tables equals ``shipped``'s, and one line per table:
    rows compared, and the first differing row and its columns."""
    lines, same = [], True
    for table, rows in fresh.items():
        old = shipped.get(table, [])
        n = min(len(rows), len(old))
        bad = [i for i in range(n) if _plain(rows[i]) != _plain(old[i])]
        detail = ""
        if bad:
            i = bad[0]
            cols = sorted(k for k in _plain(old[i]) if _plain(old[i]).get(k) != _plain(rows[i]).get(k))
            detail = f"; first differing row {i}: {cols}"
        lines.append(f"{table}: {n - len(bad)}/{n} rows identical{detail}")
        same &= not bad and n > 0
    return same, lines


def _plain(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in WALL_CLOCK}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkpoint", help="a shipped trainer checkpoint (.pt)")
    p.add_argument("--experiment", help="its recipe (configs/experiment/<name>.yaml), if it records none")
    p.add_argument("--episodes", type=int, help="EM-RL / PPO: episodes of the re-run")
    p.add_argument("--iterations", type=int, help="PSO: iterations of the re-run")
    p.add_argument("--run-dir", help="the re-run's folder (default: a temporary one)")
    a = p.parse_args()
    shipped = torch.load(a.checkpoint, map_location="cpu")
    experiment = a.experiment or shipped["config"].get("experiment")
    if not experiment:
        p.error(f"{a.checkpoint} records no experiment: name its recipe with --experiment")
    budget = ([f"trainer.episodes={a.episodes}"] if a.episodes else []) + (
        [f"trainer.iterations={a.iterations}"] if a.iterations else [])
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(a.run_dir or Path(tmp) / "run")
        cmd = [sys.executable, "scripts/train.py", f"experiment={experiment}", f"seed={shipped['config']['seed']}",
               f"run_dir={run}", *budget]
        print(" ".join(cmd[1:]), flush=True)
        subprocess.run(cmd, cwd=ROOT, check=True)
        fresh = torch.load(run / "checkpoint.pt", map_location="cpu")
    same, lines = compare(shipped["history"], fresh["history"])
    print("\n".join(lines))
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
