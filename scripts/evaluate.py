"""Evaluate a B4LC controller over batched episodes and print the paper's Table I.

    python scripts/evaluate.py controller=optimized task=walk episodes=30
    python scripts/evaluate.py task=rough episodes=30 checkpoint=checkpoints/cfv_rough.pt
    python scripts/evaluate.py episodes=30 push_force=[300,0,0] push_time=3.0 push_duration=0.2
    python scripts/evaluate.py task=slope slope_deg=-5 episodes=30
    python scripts/evaluate.py task=steps step_height=-0.10 episodes=30

Episode i runs robot i of one batched env, seeded ``seed + i``; it ends at a fall, at ``steps``
walking steps (success) or after ``time_limit`` s. With ``baseline=<preset>`` Table I compares it
("before") with ``controller`` ("after") on the same seeds and CFV setting (``baseline_cfv``: another). A push
(``push_force`` N on the pelvis, ``push_duration`` s from ``push_time`` s after each robot's cyclic
walking starts, :class:`b4lc_torch.perturbations.CyclicPush`) perturbs both. Metric
definitions: ``b4lc_torch.metrics``; the episodes: ``b4lc_torch.evaluation``; the text: ``b4lc_torch.reports``.
"""
from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig, ListConfig, OmegaConf

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from b4lc_torch import evaluation as E  # noqa: E402
from b4lc_torch import reports  # noqa: E402
from b4lc_torch.cli import (  # noqa: E402
    check_overrides, cfv_argument, ground_kwargs, preset_argument, remove_run_dir_on_error,
    route_controller_override)
from b4lc_torch.metrics.table1 import paired_comparison, table1_comparison  # noqa: E402
from b4lc_torch.perturbations import CyclicPush  # noqa: E402

SHIPPED_CFV = Path(__file__).resolve().parents[1] / "checkpoints" / "cfv_rough.pt"


def problem_settings(cfg: DictConfig) -> dict:
    """The :class:`~b4lc_torch.evaluation.EpisodeProblem` of the config (task, episode end, ground)."""
    return dict(task=cfg.task, steps=cfg.steps, time_limit=cfg.time_limit, compile=cfg.compile, progress=True,
                **ground_kwargs(cfg))


def make_workers(cfg: DictConfig):
    """The workers of ``backend`` / ``workers`` / ``ray.address`` (None: this process)."""
    from b4lc_torch.workers import check_backend, check_ray_address, make_workers as make

    try:
        backend = check_backend(cfg.backend, "backend")
        address = check_ray_address(cfg.ray.address)
        if isinstance(cfg.workers, bool) or not isinstance(cfg.workers, int) or cfg.workers < 1:
            raise ValueError(f"workers: must be an integer >= 1, got {cfg.workers!r}")
        return make(functools.partial(E.EpisodeProblem, **problem_settings(cfg)), cfg.workers,
                    backend, address, setting="workers")
    except ValueError as e:
        fail(e)


def fail(e: Exception):
    print("error: " + " ".join(str(e).split()), file=sys.stderr)
    sys.exit(2)


def evaluate(name: str, cfg: DictConfig, cfv: str | None, ablate=(), workers=None):
    from b4lc_torch.checkpoints import CheckpointError
    from b4lc_torch.control import load_controller

    try:
        push = None
        if cfg.push_force is not None:
            push = CyclicPush(_plain(cfg.push_force), _plain(cfg.push_time), _plain(cfg.push_duration))
        controller = load_controller(name, cfv=cfv, compile=cfg.compile, ablate_units=ablate)
        pushed = None if push is None else {"push_force": push.force.tolist(), "push_time": push.time,
                                            "push_duration": push.duration}
        # In this process the controller loaded here runs; workers load their own from the preset.
        result = E.evaluate_episodes(controller if workers is None else name, cfg.episodes, cfg.seed,
                                     cfv=cfv, ablate=ablate, push=pushed, workers=workers,
                                     **problem_settings(cfg))
    except (ValueError, FileNotFoundError, CheckpointError) as e:
        fail(e)
    if push is not None:
        result["push"] = {"force": push.force.tolist(), "time": push.time.tolist(),
                          "duration": push.duration, "pushed": result.pop("pushed")}
    return controller, result


def _plain(value):
    """A Hydra value as plain Python (a ListConfig as a list), for the push's own checks."""
    return OmegaConf.to_container(value) if isinstance(value, ListConfig) else value


@hydra.main(config_path="../configs", config_name="evaluate", version_base=None)
@remove_run_dir_on_error
def main(cfg: DictConfig) -> None:
    if isinstance(cfg.episodes, bool) or not isinstance(cfg.episodes, int) or cfg.episodes < 1:
        fail(ValueError(f"episodes: must be an integer >= 1, got {cfg.episodes!r}"))
    shipped = str(SHIPPED_CFV) if cfg.task == "rough" and SHIPPED_CFV.is_file() else None
    name, cfv = preset_argument(cfg), cfv_argument(cfg, default=shipped)
    ablate = list(cfg.ablate or [])
    workers = make_workers(cfg)
    try:
        report(cfg, name, cfv, ablate, workers)
    finally:
        if workers is not None:
            workers.close()


def report(cfg: DictConfig, name: str, cfv: str | None, ablate: list, workers) -> None:
    controller, result = evaluate(name, cfg, cfv, ablate, workers)
    kind = cfv or controller.config["cfv"]["kind"]
    slope = {"slope": f" {cfg.slope_deg:+g} deg",
             "steps": f" {cfg.stairs} x {cfg.step_height:+g} m"}.get(cfg.task, "")
    off = f", without {' and '.join(ablate)}" if ablate else ""
    print(f"{cfg.task}{slope}: {cfg.episodes} episodes, controller {name}{off}, cfv {kind}")
    if "push" in result:
        p = result["push"]
        print(f"push {p['force']} N for {p['duration']:g} s, {p['time']:g} s after cyclic walking "
              f"starts: {p['pushed']} of {cfg.episodes} robots pushed")
    print(reports.format_table(result))
    print(reports.format_gait_report(result["summary"]))
    out = dict(result, ablate=ablate) if ablate else dict(result)
    base_name = preset_argument(cfg, "baseline") if cfg.baseline else None
    base_cfv = cfv if cfg.baseline_cfv is None else cfv_argument({"cfv": cfg.baseline_cfv, "checkpoint": None})
    if base_name is not None and (base_name, base_cfv, ablate) == (name, cfv, []):
        print(f"\nbaseline {cfg.baseline} is the controller itself: no Table I")
        base_name = None
    if base_name is not None:
        _, before = evaluate(base_name, cfg, base_cfv, workers=workers)
        rows = table1_comparison(before, result)
        names = (Path(base_name).stem + ("" if cfg.baseline_cfv is None else f" cfv {cfg.baseline_cfv}"),
                 Path(name).stem)
        paired = paired_comparison(before, result, steps=cfg.steps)
        print(f"\nbaseline {names[0]}: success rate {before['summary']['success_rate']:.2f}")
        print(reports.format_table1(rows, names))
        print(reports.format_paired(paired, names))
        out.update(baseline={"controller": base_name, "cfv": base_cfv, **before}, table1=rows, paired=paired)
    if cfg.output:
        path = to_absolute_path(cfg.output)
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(out, f, indent=2, allow_nan=False)
        print(f"wrote {path}")
        if "table1" in out:
            csv_path = str(Path(path).with_suffix(".csv"))
            reports.write_table1_csv(out["table1"], csv_path, names)
            print(f"wrote {csv_path}")


if __name__ == "__main__":
    check_overrides("evaluate", sys.argv[1:])
    sys.argv = sys.argv[:1] + route_controller_override(sys.argv[1:])
    main()
