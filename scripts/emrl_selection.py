"""What EM-RL's update selects for: one CFV output of the explored theta_k against their falls and returns.

    python scripts/emrl_selection.py outputs/emrl/seed0 --output clearance --sigma 10 20

Reads a finished or interrupted ``trainer=emrl`` run folder: the episode memory of its
``checkpoint.pt`` (every explored theta_k, the return the update ranked it by, the update that ran
it) and the falls and raw returns of ``emrl_episodes.csv``. Each theta_k is summarised by the
chosen output of Eq. (10) (ankle torque N m, foot placement rad, swing knee or thigh clearance rad, after
its scale and clamp) averaged over the RBF centres, i.e. over the reflex states the grid covers.

It prints, for the thirds of the explorations by that output, how often they fell and their mean
raw return (all of them, and the walking ones), and for each ``sigma``, how much the best sigma of
each update's window (Eq. (13), ``trainer.memory_updates``) exceed the window's mean output, and
in how many updates they do: what the update of Eq. (12) moves theta towards.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from b4lc_torch.checkpoints import CheckpointError, load_checkpoint  # noqa: E402
from b4lc_torch.control.reflexes.cfv import cfv_from_layout  # noqa: E402
from b4lc_torch.objectives.emrl import EMRLLoss  # noqa: E402
from b4lc_torch.plots import EMRL_CSV, read_csv  # noqa: E402

OUTPUTS = ("ankle", "placement", "clearance")  # the CFV outputs per leg, in this order


def explored_outputs(ck: dict, output: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(value [N], memory)``: the mean of ``output`` over the RBF centres for each stored theta_k,
    in episode order, and the memory's returns, updates and episode ids in the same order."""
    net = cfv_from_layout(ck["cfv"]).net
    index = OUTPUTS.index(output)
    if index >= net.n_outputs:
        raise ValueError(f"--output {output}: the run's CFV has {net.n_outputs} output(s), "
                         f"{', '.join(OUTPUTS[:net.n_outputs])}")
    mem = ck["loss"]["_extra_state"]
    order = torch.argsort(mem["memory_episode_id"])
    theta = mem["memory_theta"][order]
    centres = net.basis.centers  # [F, 3]: the same state for both legs
    s = centres[None, :, None, :].expand(theta.shape[0], -1, net.n_legs, -1)
    with torch.no_grad():
        a = net(s, theta.to(centres.dtype))  # [N, F, legs(, outputs)]
    a = a[..., 0, index] if net.n_outputs > 1 else a[..., 0]
    memory = {k: mem[f"memory_{k}"][order].numpy() for k in ("return", "iteration", "episode_id")}
    return a.mean(1).numpy(), memory


def by_thirds(value: np.ndarray, fell: np.ndarray, raw: np.ndarray) -> list[str]:
    """Lines: the thirds of the explorations by ``value`` with their fall rate and mean raw return."""
    cuts = np.quantile(value, [1 / 3, 2 / 3])
    third = np.digitize(value, cuts)
    lines = []
    for t, name in enumerate(("lowest", "middle", "highest")):
        m = third == t
        walked = m & (fell == 0)
        lines.append(f"  {name:7s} third: mean {value[m].mean():+.3f}, fell {fell[m].mean():.2f}, raw return "
                     f"{raw[m].mean():.2f} (walking ones {raw[walked].mean():.2f}, {walked.sum()})")
    return lines


def selection_differential(value: np.ndarray, memory: dict[str, np.ndarray], sigma: int,
                           window: int | None) -> tuple[float, float]:
    """``(mean, fraction > 0)`` over the updates of (mean value of the best ``sigma`` of the
    window) - (mean value of the window), ranked by the stored return with the loss's own
    ind(k) of Eq. (13) (:meth:`EMRLLoss._best_indices`)."""
    it, ret = memory["iteration"], memory["return"]
    diffs = []
    for u in np.unique(it):
        idx = np.flatnonzero((it <= u) & ((it > u - window) if window is not None else True))
        best = idx[EMRLLoss._best_indices(torch.from_numpy(ret[idx]), sigma).numpy()]
        diffs.append(value[best].mean() - value[idx].mean())
    diffs = np.asarray(diffs)
    return float(diffs.mean()), float((diffs > 0).mean())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path, help="a trainer=emrl run folder (checkpoint.pt, emrl_episodes.csv)")
    p.add_argument("--output", choices=OUTPUTS, default="clearance", help="the CFV output to follow")
    p.add_argument("--sigma", type=int, nargs="+", default=[10, 20], help="sigma values of Eq. (13) to compare")
    args = p.parse_args(argv)
    try:
        if any(s < 1 for s in args.sigma):
            raise ValueError(f"--sigma: must be >= 1, got {args.sigma}")
        ck = load_checkpoint(args.run_dir / "checkpoint.pt", kind="emrl")
        value, memory = explored_outputs(ck, args.output)
        log = read_csv(args.run_dir / EMRL_CSV)
    except (CheckpointError, FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    rows = np.searchsorted(log["episode"], memory["episode_id"])  # the log is in episode order
    fell, raw = log["fell"][rows], log["raw_return"][rows]  # fell: the fraction of its terrains
    window = ck["config"]["trainer"].get("memory_updates")
    print(f"{args.run_dir}: {len(value)} explorations, {args.output} averaged over the RBF centres")
    print("\n".join(by_thirds(value, fell, raw)))
    for sigma in args.sigma:
        mean, frac = selection_differential(value, memory, sigma, window)
        print(f"  sigma {sigma:3d}: best of the window minus the window {mean:+.4f}, higher in {frac:.0%} of the updates")
    return 0


if __name__ == "__main__":
    sys.exit(main())
