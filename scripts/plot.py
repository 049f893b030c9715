"""Redraw the training figure of a run folder from its CSV logs.

    python scripts/plot.py outputs/pso/seed0            # Fig. 6 from pso.csv -> fig6_pso.png
    python scripts/plot.py outputs/emrl/seed0 --group 10  # Fig. 7, 10 episodes per point
    python scripts/plot.py outputs/emrl/seed0 outputs/ppo/seed0 --compare docs/cfv_learning.png
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from b4lc_torch.plots import EMRL_EVAL_CSV, mean_policy_summary, plot_learning_curves, plot_run, read_csv  # noqa: E402


def run_labels(run_dirs: list[Path]) -> dict[str, Path]:
    """A legend label per run folder: its name, or ``parent/name`` for all if names repeat
    (``emrl/seed0`` beside ``ppo/seed0``)."""
    names = [d.name for d in run_dirs]
    unique = len(set(names)) == len(names)
    return {(d.name if unique else f"{d.parent.name}/{d.name}"): d for d in run_dirs}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, nargs="+", help="run folder(s) holding pso.csv, emrl_ or ppo_episodes.csv")
    p.add_argument("--group", type=int, default=None,
                   help="Fig. 7: episodes per point (default: one point per update)")
    p.add_argument("--compare", type=Path, default=None,
                   help="PNG path: the learning curves of all the given CFV runs in one figure")
    args = p.parse_args(argv)
    try:
        if args.compare is not None:
            paths = [plot_learning_curves(run_labels(args.run_dir), args.compare, group=args.group)]
        else:
            paths = [path for d in args.run_dir for path in plot_run(d, group=args.group)]
    except FileNotFoundError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    for d in args.run_dir:
        if (d / EMRL_EVAL_CSV).is_file():
            print(f"{d}: {mean_policy_summary(read_csv(d / EMRL_EVAL_CSV))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
