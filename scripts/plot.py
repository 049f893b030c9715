"""Redraw the training figure of a run folder from its CSV logs.

    python scripts/plot.py outputs/pso/seed0            # Fig. 6 from pso.csv -> fig6_pso.png
    python scripts/plot.py outputs/emrl/seed0 --group 10  # Fig. 7, 10 episodes per point
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from b4lc_torch.plots import plot_run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="run folder holding pso.csv or emrl_episodes.csv")
    p.add_argument("--group", type=int, default=None,
                   help="Fig. 7: episodes per point (default: one point per update)")
    args = p.parse_args(argv)
    try:
        paths = plot_run(args.run_dir, group=args.group)
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
