"""The work behind ``pftrack experiment`` and ``pftrack compare`` (the CLI handlers stay thin)."""

from __future__ import annotations

from pathlib import Path

from ..errors import PftrackError


def config_from_args(args):
    from .protocol import ExperimentConfig

    over = {"fps": float(args.fps), "jobs": args.jobs, "seed": args.seed, "n_sequences": args.sequences,
            "frames": args.frames, "n_shapes": args.shapes, "db": args.db, "particles": args.particles,
            "layers": args.layers, "max_evals": args.max_evals, "speed_sequences": args.speed_sequences,
            "holdout": args.holdout, "conditions": getattr(args, "conditions", None),
            "validation_shapes": getattr(args, "validation_shapes", None)}
    for folder in args.mocap:
        if not Path(folder).is_dir():
            raise PftrackError(f"mocap folder not found: {folder}")
    if args.quick:
        if args.fps != 30:
            raise PftrackError("--quick runs at 30 fps; leave out --fps 120")
        return ExperimentConfig.quick_config(args.mocap, **over)
    return ExperimentConfig(mocap=args.mocap, **{k: v for k, v in over.items() if v is not None})


def run_experiment_command(args, log=print) -> int:
    from .figures import write_figures
    from .protocol import run_experiment
    from .report import write_report
    from .stats import format_table

    cfg = config_from_args(args)
    if cfg.n_shapes > 15:
        raise PftrackError(f"--shapes {cfg.n_shapes}: there are only 15 default body shapes")
    results = run_experiment(cfg, args.out, log=log)
    figs = write_figures(results, args.out)
    md = write_report(results, args.out)
    log(f"wrote {Path(args.out) / 'results.json'}, {md} and {len(figs)} figures "
        f"({results['seconds_total']:.0f} s)")
    print(format_table(results["statistics"], metrics=("jae_deg", "jae_relabelled_deg")))
    return 0


def compare_command(path: str, metrics=("jae_deg",)) -> str:
    from .protocol import load_results
    from .stats import format_table

    r = load_results(path)
    n = len(r["sequences"])
    held = r["config"].get("holdout", "trial")   # files before the option held out the trial
    head = (f"{path}: {n} validation sequences at {r['config']['fps']:g} fps"
            f"{' (--quick)' if r['config'].get('quick') else ''}, {held} held out; paired over sequences, "
            "d = A - B (negative: A lower)\n")
    return head + format_table(r["statistics"], metrics=tuple(metrics))


def rewrite_report(path: str) -> str:
    """Rewrite ``results.md`` and the figures beside ``results.json`` from it; returns a summary line."""
    from .figures import write_figures
    from .protocol import load_results
    from .report import write_report

    r = load_results(path)
    out = Path(path).parent
    figs = write_figures(r, out)
    md = write_report(r, out)
    return f"wrote {md} and {len(figs)} figures from {path}"
