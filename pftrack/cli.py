"""The ``pftrack`` command line: argument parsing and thin handlers, no algorithms.

Errors a user can cause are printed in one line and give exit status 2;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from . import __version__
from .errors import PftrackError

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def _positive_float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {s}")
    return v


def _positive_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {s}")
    return v


def _say(args, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg, file=sys.stderr)


# -- shapes ------------------------------------------------------------------------------------

def _shapes_from_args(args) -> list:
    from .render.shapes import default_shapes, get_shape, shape_from_json

    if getattr(args, "shape_file", None):
        return [shape_from_json(p) for p in args.shape_file]
    if getattr(args, "shape", None):
        return [get_shape(args.shape)]
    shapes = default_shapes()
    n = getattr(args, "shapes", None)
    if n is not None:
        if n > len(shapes):
            raise PftrackError(f"--shapes {n}: there are only {len(shapes)} default shapes")
        shapes = shapes[:n]
    return shapes


# -- db ----------------------------------------------------------------------------------------

def cmd_db_build(args) -> int:
    from .database import build_database
    from .sources import default_motions, motions_from_folders

    t0 = time.perf_counter()
    if args.default:
        motions = default_motions(args.walks, args.seconds, args.fps, seed=args.seed)
        source = "embedded gait model"
    else:
        motions = motions_from_folders(args.mocap, exclude=args.exclude)
        source = ", ".join(str(p) for p in args.mocap)
    shapes = _shapes_from_args(args)
    t1 = time.perf_counter()
    db = build_database(motions, shapes, fps=args.fps, height_px=args.height, jobs=args.jobs)
    db.meta.update(source=source, seed=args.seed if args.default else None)
    db.save(args.out)
    t2 = time.perf_counter()
    _say(args, f"wrote {args.out}: {len(db)} frames, {len(db.sequences)} sequences "
               f"({len(motions)} motions x {len(shapes)} shapes) at {args.fps:g} fps; "
               f"read {t1 - t0:.1f} s, built {t2 - t1:.1f} s")
    return 0


def cmd_db_info(args) -> int:
    from .database import MotionDatabase

    db = MotionDatabase.load(args.db)
    info = {"frames": len(db), "sequences": len(db.sequences), "motions": len(db.motions),
            "shapes": sorted({s.shape for s in db.sequences}), "fps": db.fps, "meta": db.meta}
    print(json.dumps(info, indent=2))
    return 0


# -- render ------------------------------------------------------------------------------------

def cmd_render(args) -> int:
    from .mocap.load import load_motion
    from .outputs import write_render
    from .render.renderer import render_sequence
    from .motion3d import resample
    from .sideview import to_camera

    motion = load_motion(args.motion, asf=args.asf, fps=args.source_fps)
    cam = to_camera(motion)
    if args.fps:
        cam = resample(cam, args.fps)
    (shape,) = _shapes_from_args(args) if (args.shape or args.shape_file) else _default_shape()
    result = render_sequence(cam, shape, height_px=args.height, parts=args.parts)
    write_render(args.out, result, source=str(args.motion))
    _say(args, f"wrote {result.masks.shape[0]} frames ({result.masks.shape[2]}x"
               f"{result.masks.shape[1]} px) to {args.out}")
    return 0


def _default_shape():
    from .render.shapes import default_shapes

    return [default_shapes()[0]]


# -- gait --------------------------------------------------------------------------------------

def cmd_gait_fit(args) -> int:
    from .gait.fit import fit_from_folder

    if not Path(args.mocap).is_dir():
        raise PftrackError(f"mocap folder not found: {args.mocap}")
    model = fit_from_folder(args.mocap)
    out = args.out or _default_gait_path()
    model.save(out)
    _say(args, f"wrote gait model to {out}")
    return 0


def _default_gait_path() -> Path:
    return Path(__file__).resolve().parent / "data" / "gait_model.json"


# -- demo ------------------------------------------------------------------------------------

def cmd_demo(args) -> int:
    from .demo import run_demo

    r = run_demo(args.out, n_frames=args.frames, seed=args.seed, warn=lambda m: _say(args, m))
    swap = "" if r["left_right"] == "as the truth" else (
        f" (left and right came out swapped: {r['joint_angle_error_up_to_left_right_deg']:.2f} deg "
        "against the swapped truth)")
    print(f"demo: {r['frames']} frames of a held-out walk (shape {r['shape']}), automatic initialisation, "
          f"joint angle error {r['joint_angle_error_deg']:.2f} deg{swap}, "
          f"{r['frames_tracked_per_second']:.1f} frames/s; poses in {Path(args.out) / 'poses.csv'}, "
          f"report in {Path(args.out) / 'report.json'}")
    return 0


# -- body ------------------------------------------------------------------------------------

def cmd_body_build(args) -> int:
    from .body import build_from_annotation, build_from_render, save_model

    if args.from_render:
        if args.joints:
            raise PftrackError("--joints goes with --mask, not with --from-render (the render has truth.csv)")
        model = build_from_render(args.from_render, frame=args.frame, kind=args.model, K=args.K)
    else:
        if not args.joints:
            raise PftrackError("--mask needs --joints J.json (the 15 joints of that frame)")
        model = build_from_annotation(args.mask, args.joints, kind=args.model, K=args.K)
    save_model(model, args.out)
    rep = model.source.get("replicated") or {}
    _say(args, f"wrote {args.out}: {model.kind} body model, K={model.K}, height {model.height_px:g} px"
               + (f"; replicated {', '.join(f'{h} from {v}' for h, v in rep.items())}" if rep else ""))
    return 0


# -- bench -----------------------------------------------------------------------------------

def cmd_bench_likelihood(args) -> int:
    from .bench.likelihood import run_likelihood_benchmark

    res = run_likelihood_benchmark(particles=args.particles, repeats=args.repeats, verbose=not args.json)
    if args.json:
        print(json.dumps(res, indent=2))
    return 0


# -- track -----------------------------------------------------------------------------------

def cmd_track(args) -> int:
    from .track.overrides import parse_overrides
    from .track.tracker import TrackerSettings, effort_settings
    from .progress import for_cli
    from .video import Interrupted, TrackOptions, track_inputs

    if args.effort != "default" and (args.method != "apf" or args.search != "partitioned"):
        raise PftrackError(f"--effort {args.effort} sets the partitioned apf search's budget; it does not go with "
                           f"--method {args.method} --search {args.search}")
    kw = {"method": args.method, "dynamics": args.dynamics, "search": args.search,
          **effort_settings(args.effort, args.subject_in_database)}
    if args.particles is not None:
        kw["particles"] = args.particles
    if args.layers is not None:
        kw["stage_layers" if args.search == "partitioned" else "layers"] = args.layers
    if args.refine_evals:
        kw["refine_evals"] = args.refine_evals
    if args.restarts is not None:
        kw["restarts"] = args.restarts
    kw.update(parse_overrides(args.set))
    TrackerSettings(**kw)                                  # refuse bad settings before any input
    opts = TrackOptions(db=args.db, body=args.body, init=args.init, masks=args.masks,
                        save_masks=args.save_masks, overlay=args.overlay, fps=args.fps,
                        segmentation=args.silhouettes, direction=args.direction, input_kind=args.input_kind,
                        settings=kw,
                        seed=args.seed, model_kind=args.model, force=args.force, argv=sys.argv[1:])
    if args.jobs > 1 and args.dask:
        raise PftrackError("--jobs and --dask exclude each other: the Dask workers decide the parallelism")
    try:
        summary = track_inputs(args.inputs, args.out, opts, progress=for_cli(args.quiet, args.verbose),
                               warn=lambda m: _say(args, m), say=lambda m: _say(args, m),
                               jobs=args.jobs, dask=args.dask)
    except Interrupted as e:
        c = e.summary.get("counts", {})
        done = c.get("done", 0) + c.get("skipped", 0)
        where = f"; {Path(args.out) / 'summary.json'} lists them" if e.summary else ""
        print(f"pftrack: interrupted: {done} of {len(e.summary.get('inputs', [])) or '?'} inputs done{where}; "
              "run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    failed = [e for e in summary["inputs"] if e["status"] == "failed"]
    if len(summary["inputs"]) == 1 and failed:
        raise PftrackError(failed[0]["reason"])
    for e in failed:
        print(f"pftrack: error: {e['name']}: {e['reason']}", file=sys.stderr)
    if failed:
        _say(args, f"{len(summary['inputs']) - len(failed)} of {len(summary['inputs'])} inputs done; "
                   f"see {Path(args.out) / 'summary.json'}")
        return EXIT_USAGE
    return 0


def cmd_evaluate(args) -> int:
    from .api import evaluate_files

    r = evaluate_files(args.pred, args.truth)
    if args.json:
        print(json.dumps(r, indent=2))
        return 0

    def deg(v):
        return "n/a" if v is None else f"{v:.2f} deg"

    n0 = r["init_frames"]
    print(f"frames: {r['frames']} ({r['frames_evaluated']} with both poses known)")
    print(f"joint angle error: {deg(r['joint_angle_error_deg'])} "
          f"({deg(r['joint_angle_error_after_init_deg'])} after the {n0} initial frames)")
    print(f"  with left and right exchanged where that fits better (one relabelling of the whole track): "
          f"{deg(r['joint_angle_error_relabelled_deg'])}")
    fx = r["frames_exchanged"]
    print(f"frames exchanged: {'n/a' if fx is None else f'{100 * fx:.0f} %'} (the truth with left and right "
          f"exchanged more than {r['exchange_margin_deg']:g} deg closer)")
    print(f"virtual angle error: {deg(r['virtual_angle_error_deg'])} "
          f"({deg(r['virtual_angle_error_after_init_deg'])} after the {n0} initial frames; "
          "the hip and shoulder offsets from the root, not joints)")
    rule = r["failure_rule"]
    print(f"frames until failure: {r['frames_until_failure']} of {r['frames']} "
          f"(failure: joint error above {rule['threshold_deg']:g} deg for {rule['run']} frames)")
    print("frames per status: " + ", ".join(f"{k} {v}" for k, v in r["frames_per_status"].items()))
    return 0


# -- experiment (the paper's Sec. 3 protocol) and its statistics --------------------------------

def cmd_experiment(args) -> int:
    from .evaluation.experiment_cli import run_experiment_command

    return run_experiment_command(args, log=lambda m: _say(args, m))


def cmd_compare(args) -> int:
    from .evaluation.experiment_cli import compare_command

    print(compare_command(args.results, metrics=args.metric))
    if args.write_report:
        from .evaluation.experiment_cli import rewrite_report

        _say(args, rewrite_report(args.results))
    return 0


def _add_experiment_commands(sub, common) -> None:
    x = sub.add_parser("experiment", parents=[common], help="run the paper's validation protocol (Sec. 3)",
                       description="Run the paper's validation protocol (its Section 3) on mocap trials.\n\n"
                                   "Tracks seeded validation sequences (trials x body shapes, each against the\n"
                                   "database without every trial of its subject, or with --holdout trial without\n"
                                   "its trial) under LD/GD x DM/CM x apf/optimizer and writes OUT/results.json,\n"
                                   "OUT/results.md and the figures. Every error is reported as labelled, with the\n"
                                   "better left/right labelling of the whole track, and by the frames exchanged.",
                       epilog="example:\n  pftrack experiment --mocap ../shared/data/cmu ../shared/data/cmu-more "
                              "--holdout subject --fps 30 --jobs 2 --out exp30\n"
                              "  pftrack experiment --mocap ../shared/data/cmu --quick --out exp_quick")
    x.add_argument("--mocap", required=True, nargs="+", metavar="DIR",
                   help="mocap folder(s) (trials.csv, AMC+ASF); trial names must be unique across them")
    x.add_argument("--holdout", choices=("subject", "trial"), default="subject",
                   help="subject: track each sequence against the database without any trial of its "
                        "subject, sequences stratified over subjects (default; needs two subjects); "
                        "trial: without its own trial only")
    x.add_argument("--out", required=True, metavar="DIR", help="output folder")
    x.add_argument("--fps", type=int, choices=(120, 30), default=30,
                   help="120: the 120 fps trials at 120 fps (the paper); 30: all trials resampled (default)")
    x.add_argument("--quick", action="store_true",
                   help="3 sequences of 20 frames, small budgets, 3 shapes at 30 fps (about a minute)")
    x.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (default 1)")
    x.add_argument("--seed", type=int, default=0, help="seed of the sequence choice and the trackers (default 0)")
    x.add_argument("--sequences", type=_positive_int, metavar="N", help="validation sequences (default 18)")
    x.add_argument("--frames", type=_positive_int, metavar="N", help="cap on each sequence's frames (default: all)")
    x.add_argument("--shapes", type=_positive_int, metavar="N",
                   help="first N default body shapes, in the database (default 15)")
    x.add_argument("--validation-shapes", choices=("database", "unseen"), default="database",
                   help="bodies of the tracked sequences: database (the database's shapes, the paper's "
                        "protocol; default) or unseen (the three bodies outside the presets, never in the "
                        "database nor used for tuning)")
    x.add_argument("--db", metavar="DB.npz", help="prebuilt database at --fps with those shapes (default: build it)")
    x.add_argument("--particles", type=_positive_int, metavar="P", help="apf: particles per layer")
    x.add_argument("--layers", type=_positive_int, metavar="L", help="apf: annealing layers")
    x.add_argument("--max-evals", type=_positive_int, metavar="E", help="optimizer: evaluations per frame")
    x.add_argument("--conditions", nargs="+", metavar="COND",
                   help="run only these conditions, e.g. LD+DM/apf LD+DM/optimizer (default: all 8)")
    x.add_argument("--speed-sequences", type=int, metavar="N",
                   help="sequences of the speed-accuracy sweep (default 3; 0 skips it)")
    x.set_defaults(func=cmd_experiment)
    c = sub.add_parser("compare", parents=[common], help="print the statistics table of an experiment",
                       description="Print the paired statistics of the conditions of an experiment's "
                                   "results.json.",
                       epilog="example:\n  pftrack compare --results exp_quick/results.json --metric jae_deg "
                              "s_per_frame")
    c.add_argument("--results", required=True, metavar="results.json", help="written by `pftrack experiment`")
    c.add_argument("--metric", nargs="+", default=["jae_deg"],
                   choices=("jae_deg", "jae_relabelled_deg", "frames_exchanged", "vae_deg",
                            "frames_until_failure", "s_per_frame"),
                   help="metrics to show (default jae_deg; jae_relabelled_deg: with the better left/right "
                        "labelling of each track; frames_exchanged: fraction of frames with left and right "
                        "exchanged)")
    c.add_argument("--write-report", action="store_true",
                   help="also rewrite results.md and the figures beside results.json from it")
    c.set_defaults(func=cmd_compare)


# -- analyse (gait report from a track) ----------------------------------------------------------

def cmd_analyse(args) -> int:
    from .analysis.files import analyse_track

    for k, d in enumerate(args.track_dirs):
        out = None
        if args.out:
            out = Path(args.out) / (Path(d).resolve().name or f"track{k}") if len(args.track_dirs) > 1 \
                else Path(args.out)
        doc = analyse_track(d, out, stature_m=args.stature_m, fps=args.fps)
        where = out or Path(doc["source"]).parent
        _say(args, f"{d}: {len(doc['cycles'])} cycles, cadence {doc['cadence_steps_per_min']} steps/min; "
                   f"wrote {where}/gait.json, gait.csv, cycles.png, report.html")
    return 0


def _add_analyse_command(sub, common) -> None:
    a = sub.add_parser("analyse", parents=[common], help="gait events, parameters and curves of tracks",
                       description="Write a gait report (events, cycles, parameters, knee and hip curves) of tracks.\n\n"
                                   "Reads each TRACK_DIR's poses.csv (and run.json: frame rate, walking direction,\n"
                                   "where left/right come from) and writes gait.json, gait.csv, cycles.png and\n"
                                   "report.html beside it or into --out (docs/gait_analysis.md).",
                       epilog="example:\n  pftrack analyse track35_10 --stature-m 1.75")
    a.add_argument("track_dirs", nargs="+", metavar="TRACK_DIR",
                   help="`pftrack track` output folder (or a poses.csv file)")
    a.add_argument("--out", metavar="DIR", help="output folder (several inputs: DIR/NAME/; default: beside the poses)")
    a.add_argument("--stature-m", type=_positive_float, metavar="H",
                   help="the subject's standing height in metres: step length and speed in metres too")
    a.add_argument("--fps", type=_positive_float, metavar="F",
                   help="frame rate (default: run.json's, else from the time_s column)")
    a.set_defaults(func=cmd_analyse)


# -- parser ------------------------------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    """The parser of pftrack and, through ``add_subparsers`` (which makes its own class), of every
    subcommand: descriptions and the example epilogs keep their line breaks."""

    def __init__(self, *args, formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        self._given = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def _missing_groups(self) -> list[str]:
        """The required mutually exclusive groups (e.g. ``--mocap | --default``) none of whose options
        was given, each as ``--a or --b``."""
        given = [a.split("=", 1)[0] for a in getattr(self, "_given", []) if a.startswith("--") and len(a) > 2]

        def present(action) -> bool:       # argparse accepts unambiguous prefixes (--def for --default)
            return any(o == g or o.startswith(g) for o in action.option_strings for g in given)

        return [" or ".join(a.option_strings[0] for a in g._group_actions)
                for g in self._mutually_exclusive_groups if g.required and not any(map(present, g._group_actions))]

    def error(self, message):
        # argparse stops at the missing required options before it checks a required group: name both.
        prefix = "the following arguments are required: "
        if message.startswith(prefix) and (groups := self._missing_groups()):
            message = prefix + ", ".join(groups + [message[len(prefix):]])
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="pftrack",
        description="Track the 2D pose of a walking person in side-view video.\n\n"
                    "The local models of Wang, Deng, Qiu, Xia and Wang (ICIP 2009) with an annealed\n"
                    "particle search; `pftrack COMMAND --help` describes each command.",
        epilog="example:\n  pftrack demo --out demo_out")
    p.add_argument("--version", action="version", version=f"pftrack {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    # The same flags after the subcommand; SUPPRESS keeps them from resetting the top level's.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks on errors")
    common.add_argument("--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="print nothing but errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    db = sub.add_parser("db", parents=[common], help="build or inspect a motion database",
                        description="Build or inspect a motion database of rendered walks (poses and silhouette "
                                    "features).",
                        epilog="example:\n  pftrack db build --default --fps 30 --out default30.npz")
    dbs = db.add_subparsers(dest="db_command", metavar="SUBCOMMAND")
    dbs.required = True
    b = dbs.add_parser("build", parents=[common], help="build a motion database from mocap or the embedded gait model",
                       description="Build a motion database from mocap folders or from the embedded gait model.\n\n"
                                   "Every motion is resampled to --fps and rendered with every body shape; each\n"
                                   "row holds the 14 side-view bone angles, the root and the 150-bin silhouette\n"
                                   "feature (file format: docs/formats.md).",
                       epilog="example:\n  pftrack db build --mocap ../shared/data/cmu --fps 30 --exclude 35_10 "
                              "--out cmu30.npz")
    src = b.add_mutually_exclusive_group(required=True)
    src.add_argument("--mocap", nargs="+", metavar="DIR", help="mocap folder(s) (trials.csv, AMC+ASF, BVH)")
    src.add_argument("--default", action="store_true", help="sample walks from the embedded gait model")
    b.add_argument("--fps", type=_positive_float, required=True, help="target frame rate")
    b.add_argument("--exclude", nargs="+", default=[], metavar="TRIAL",
                   help="--mocap: leave these trials out (e.g. the one you will track)")
    sh = b.add_mutually_exclusive_group()
    sh.add_argument("--shapes", type=_positive_int, metavar="N", help="use the first N default body shapes (default: all 15)")
    sh.add_argument("--shape-file", nargs="+", metavar="S.json", help="body shape JSON spec(s)")
    b.add_argument("--out", required=True, metavar="DB.npz", help="output database file")
    b.add_argument("--height", type=_positive_float, default=100, metavar="PX",
                   help="person height in pixels for the silhouette features (default 100)")
    b.add_argument("--jobs", type=_positive_int, default=2, help="worker processes (default 2)")
    b.add_argument("--walks", type=_positive_int, default=20, help="--default: number of sampled walks (default 20)")
    b.add_argument("--seconds", type=_positive_float, default=4.0, help="--default: seconds per walk (default 4)")
    b.add_argument("--seed", type=int, default=0, help="--default: random seed (default 0)")
    b.set_defaults(func=cmd_db_build)
    i = dbs.add_parser("info", parents=[common], help="describe a motion database file",
                       description="Print the size, body shapes, frame rate and build settings of a database as "
                                   "JSON.",
                       epilog="example:\n  pftrack db info cmu30.npz")
    i.add_argument("db", metavar="DB.npz")
    i.set_defaults(func=cmd_db_info)

    r = sub.add_parser("render", parents=[common], help="render a mocap trial as binary silhouettes with true poses",
                       description="Render a mocap trial as binary silhouettes with its true poses.\n\n"
                                   "Writes OUT/frames/*.png, OUT/truth.csv (the poses.csv format), OUT/meta.json\n"
                                   "and, with --parts, the per-part masks OUT/parts/PART/*.png.",
                       epilog="example:\n  pftrack render --motion 07_01.amc --asf 07.asf --fps 30 --parts "
                              "--out render_07_01")
    r.add_argument("--motion", required=True, metavar="FILE", help=".amc (with --asf) or .bvh file")
    r.add_argument("--asf", metavar="FILE", help="ASF skeleton of an .amc motion")
    r.add_argument("--source-fps", type=_positive_float, metavar="F",
                   help="frame rate of the motion file (default: 120 for AMC, the BVH frame time)")
    rs = r.add_mutually_exclusive_group()
    rs.add_argument("--shape", metavar="NAME", help="a default body shape by name (see docs/renderer.md)")
    rs.add_argument("--shape-file", nargs=1, metavar="S.json", help="a body shape JSON spec")
    r.add_argument("--fps", type=_positive_float, metavar="F", help="output frame rate (default: the source's)")
    r.add_argument("--height", type=_positive_float, default=200, metavar="PX",
                   help="person height in pixels (default 200)")
    r.add_argument("--parts", action="store_true", help="also write per-part masks")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder")
    r.set_defaults(func=cmd_render)

    d = sub.add_parser("demo", parents=[common], help="the main job on the embedded default (no data needed)",
                       description="Track a held-out walk of the embedded gait model and print its joint angle "
                                   "error.\n\n"
                                   "Needs no data: a gait-model walk rendered with the held-out body shape\n"
                                   "into DIR/frames (its true poses in DIR/truth.csv) is tracked exactly as\n"
                                   "`pftrack track DIR/frames --out DIR` tracks it (automatic initialisation,\n"
                                   "default body model and database); the outputs of pftrack track and\n"
                                   "DIR/report.json (errors against the truth, frames per second) go to --out.",
                       epilog="example:\n  pftrack demo --out demo_out --frames 60")
    d.add_argument("--out", default="pftrack_demo", metavar="DIR", help="output folder (default pftrack_demo)")
    d.add_argument("--frames", type=_positive_int, default=90, metavar="N", help="frames to render (default 90)")
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.set_defaults(func=cmd_demo)

    g = sub.add_parser("gait", parents=[common], help="the embedded generative gait model",
                       description="Refit the embedded generative gait model (docs/gait_model.md).",
                       epilog="example:\n  pftrack gait fit --mocap ../shared/data/cmu --out gait_model.json")
    gs = g.add_subparsers(dest="gait_command", metavar="SUBCOMMAND")
    gs.required = True
    gf = gs.add_parser("fit", parents=[common], help="fit the gait model from mocap trials",
                       description="Fit the gait model to mocap walking trials and write its coefficients as "
                                   "JSON.\n\nWithout --out it replaces the package's own gait_model.json.",
                       epilog="example:\n  pftrack gait fit --mocap ../shared/data/cmu --out gait_model.json")
    gf.add_argument("--mocap", required=True, metavar="DIR", help="mocap folder (trials.csv, AMC+ASF, BVH)")
    gf.add_argument("--out", metavar="FILE", help="output JSON (default: the package's gait_model.json)")
    gf.set_defaults(func=cmd_gait_fit)

    bo = sub.add_parser("body", parents=[common], help="build body models (deformable or cardboard)",
                        description="Build the body model of the tracked person (deformable or cardboard).",
                        epilog="example:\n  pftrack body build --from-render render_07_01 --frame 0 --out body.json")
    bos = bo.add_subparsers(dest="body_command", metavar="SUBCOMMAND")
    bos.required = True
    bb = bos.add_parser("build", parents=[common],
                        help="build a body model from a rendered frame or an annotated real frame",
                        description="Build a body model from a rendered frame or from an annotated real frame.\n\n"
                                    "--from-render takes a folder of `pftrack render --parts`; --mask and --joints\n"
                                    "a real frame's silhouette and its 15 joints (docs/body_models.md).",
                        epilog="example:\n  pftrack body build --from-render render_07_01 --frame 0 --out body.json")
    bsrc = bb.add_mutually_exclusive_group(required=True)
    bsrc.add_argument("--from-render", metavar="DIR", help="render folder written by `pftrack render --parts`")
    bsrc.add_argument("--mask", metavar="M.png", help="silhouette of a real frame (with --joints)")
    bb.add_argument("--joints", metavar="J.json", help="the 15 joints of the --mask frame (docs/body_models.md)")
    bb.add_argument("--frame", type=int, default=0, metavar="K", help="--from-render: frame index (default 0)")
    bb.add_argument("--model", choices=("deformable", "cardboard"), default="deformable",
                    help="model kind (default deformable)")
    bb.add_argument("--K", type=_positive_int, default=64, metavar="N",
                    help="vertices per part contour of the deformable model (default 64)")
    bb.add_argument("--out", required=True, metavar="BODY.json", help="output body model file")
    bb.set_defaults(func=cmd_body_build)

    be = sub.add_parser("bench", parents=[common], help="benchmarks (print numbers, optionally JSON)",
                        description="Benchmarks that print measured numbers (JSON with --json).",
                        epilog="example:\n  pftrack bench likelihood --particles 500 --repeats 3")
    bes = be.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    bes.required = True
    bl = bes.add_parser("likelihood", parents=[common], help="particles per second of the silhouette likelihood",
                        description="Measure how many particles per second the silhouette likelihood scores.\n\n"
                                    "Compares the numba kernel on all threads and on one thread with a per-particle\n"
                                    "OpenCV and NumPy loop (docs/performance.md).",
                        epilog="example:\n  pftrack bench likelihood --particles 500 --repeats 3 --json")
    bl.add_argument("--particles", type=_positive_int, default=2000, metavar="N",
                    help="particles per timed run (default 2000)")
    bl.add_argument("--repeats", type=_positive_int, default=5, metavar="R",
                    help="timed runs per variant (default 5)")
    bl.add_argument("--json", action="store_true", help="print the result as JSON instead of the report")
    bl.set_defaults(func=cmd_bench_likelihood)

    t = sub.add_parser("track", parents=[common], help="track the 2D pose in frames folders and videos",
                       epilog="example:\n  pftrack track r35_10/frames --db cmu30.npz --body body.json "
                              "--init r35_10/truth.csv --out track35_10",
                       description="Track the 2D pose of a walking person in frames folders and videos.\n\n"
                                   "Each INPUT is a folder of frames (PNG/JPEG/BMP/TIFF, natural sort order:\n"
                                   "frame10 after frame9), a video file OpenCV can read, or a folder holding\n"
                                   "several of these. Frames that are binary masks are used as they are, others\n"
                                   "are segmented against a median background. One input writes\n"
                                   "OUT_DIR/poses.csv, poses.json, angles.png, run.json and the gait report\n"
                                   "(gait.json, gait.csv, cycles.png, report.html: see `pftrack analyse`);\n"
                                   "several write them under OUT_DIR/NAME/, and OUT_DIR/summary.json lists\n"
                                   "each input as done, skipped or failed. Finished inputs are skipped on a\n"
                                   "re-run (--force to redo). File formats: docs/formats.md.")
    t.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="frames folder, video file, or a folder of those")
    t.add_argument("--db", metavar="DB.npz",
                   help="motion database (`pftrack db build`; default: the embedded default sampled from "
                        "the gait model at the input's fps, cached in OUT_DIR/.cache)")
    t.add_argument("--body", metavar="BODY.json",
                   help="body model in the frames' pixel scale (`pftrack body build`; default: a generic "
                        "deformable model fitted to the first silhouette's height and, by the likelihood at "
                        "the initial poses, its width)")
    t.add_argument("--out", required=True, metavar="OUT_DIR", help="output folder")
    t.add_argument("--init", metavar="auto|FILE|DIR", default="auto",
                   help="the poses of frames 0 and 1: auto (the default) finds them from the first "
                        "silhouettes and the motion database (left and right may come out swapped: a "
                        "binary silhouette cannot tell them apart); or labels.json (the 15 joints of "
                        "frames 0 and 1) or a poses.csv whose frames 0 and 1 give them; with several "
                        "inputs a folder of NAME.json/NAME.csv")
    t.add_argument("--masks", metavar="DIR",
                   help="take the silhouettes from this folder of masks (DIR/NAME/ with several inputs)")
    t.add_argument("--silhouettes", choices=("auto", "binary", "median", "mog2", "knn", "background"),
                   default="auto",
                   help="binary: the frames are masks; median, mog2, knn: background subtraction against "
                        "a median background, OpenCV's MOG2 or KNN model (background: the old name of "
                        "median); default auto: binary if the first frames are masks, else median")
    t.add_argument("--save-masks", action="store_true", help="write the masks used to OUT/masks/")
    t.add_argument("--overlay", choices=("none", "png", "mp4"), default="none",
                   help="draw the posed body model's outline and skeleton on the frames: "
                        "OUT/overlay/*.png or OUT/overlay.mp4 (default none)")
    t.add_argument("--direction", choices=("auto", "ltr", "rtl"), default="auto",
                   help="walking direction; a right-to-left walk is mirrored for tracking and mapped back "
                        "(default auto: from the silhouette's motion; for aligned silhouettes from the "
                        "better fit of the first frames either way)")
    t.add_argument("--input-kind", choices=("auto", "video", "aligned"), default="auto",
                   help="video: a walker crossing the frame; aligned: gait-dataset silhouettes cropped to the "
                        "person, scaled to the frame height and centred (default auto: detected)")
    t.add_argument("--force", action="store_true", help="redo inputs that are already done")
    t.add_argument("--method", choices=("apf", "optimizer"), default="apf",
                   help="MAP search: annealed particle search or Powell optimizer (default apf)")
    t.add_argument("--dynamics", choices=("local", "global"), default="local",
                   help="local AR(2) per frame or one global AR(2) (default local)")
    t.add_argument("--model", choices=("deformable", "cardboard"),
                   help="body model kind; must match BODY.json (default: the file's kind)")
    t.add_argument("--search", choices=("partitioned", "flat"), default="partitioned",
                   help="apf: anneal trunk, legs, arms in turn, or all 16 DOF at once (default partitioned)")
    t.add_argument("--particles", type=_positive_int, metavar="P", help="apf: particles per layer")
    t.add_argument("--layers", type=_positive_int, metavar="L",
                   help="apf: annealing layers (per stage for the partitioned search)")
    t.add_argument("--refine-evals", type=_positive_int, metavar="E",
                   help="apf: polish the best particle with E Powell evaluations per frame (default off; "
                        "docs/results.md measures it)")
    t.add_argument("--effort", choices=("default", "thorough"), default="default",
                   help="apf: the search's budget. thorough: 600 particles x 3 layers per stage, wider priors "
                        "on the legs and the dynamics and the mean of 2 restarts, for closer knee and hip curves in "
                        "the gait report; "
                        "many times slower (docs/gait_analysis.md measures both); --particles, --layers and "
                        "--restarts still override (default: default)")
    t.add_argument("--restarts", type=_positive_int, metavar="K",
                   help="track each input K times (seeds SEED, SEED+1, ...) and write the per-frame mean, each "
                        "track relabelled onto the one of lowest energy; K times the time (default 1)")
    t.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="set a TrackerSettings field after the options above (repeat for several), e.g. "
                        "fill_unobservable=true or \"weights=[60, 1, 0.3]\" (the fields: docs/formats.md, "
                        "run.json settings)")
    t.add_argument("--subject-in-database", action="store_true",
                   help="--db holds other trials of the person tracked: the tighter static prior chosen "
                        "leave-trial-out (default: the wider one for people the database has never seen)")
    t.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    t.add_argument("--fps", type=_positive_float, metavar="F",
                   help="frame rate (default: the video's, else the database's, else 25); a --db at another "
                        "rate is resampled to it")
    t.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                   help="inputs tracked at once in N worker processes (default 1)")
    t.add_argument("--dask", metavar="ADDRESS",
                   help="run one task per input on this Dask scheduler (tcp://HOST:8786; needs "
                        "pftrack[dask] and the same paths on the workers)")
    t.add_argument("--verbose", action="store_true",
                   help="print a log line per input (segmentation, direction, fps, database, body, timing)")
    t.set_defaults(func=cmd_track)

    ev = sub.add_parser("evaluate", parents=[common], help="errors of a track against the true poses",
                        description="Score a track against the true poses of the same frames.\n\n"
                                    "Prints the joint and virtual angle errors (DESIGN.md), the frames until\n"
                                    "failure and the frames per status of a poses.csv track.",
                        epilog="example:\n  pftrack evaluate --pred track35_10/poses.csv --truth r35_10/truth.csv")
    ev.add_argument("--pred", required=True, metavar="POSES.csv", help="the track (`pftrack track`)")
    ev.add_argument("--truth", required=True, metavar="TRUTH.csv", help="the true poses of the same frames")
    ev.add_argument("--json", action="store_true", help="print JSON, with the per-frame errors")
    ev.set_defaults(func=cmd_evaluate)
    _add_experiment_commands(sub, common)
    _add_analyse_command(sub, common)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pftrack`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except PftrackError as e:
        if args.debug:
            raise
        print(f"pftrack: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("pftrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
