"""Gait analysis against mocap: the analysis of true side-view poses, and of tracks, vs 3D foot contacts.

For each trial the reference events come from the 3D mocap itself (:mod:`pftrack.analysis.mocap_events`)
and its parameters and curves from the same cycle code as the analysis (3D knee flexion, sagittal
hip flexion). The *truth* row analyses the trial's side-view projection (the poses ``pftrack render``
writes to ``truth.csv``) resampled to ``--fps``; a *track* row analyses a ``pftrack track`` output.

Run::

    python -m pftrack.analysis.validate --mocap ../shared/data/cmu ../shared/data/cmu-more \\
        --trials 07_01 35_10 39_01 [--track 35_10=t_35_10 ...] [--json validation.json]

Columns: event timing mean absolute error in frames at ``--fps`` (heel strike, toe off), mocap events
without an analysis event of their leg and kind within 0.25 s (and of their kind on either leg: blind
to a left/right exchange), cadence % error, then per leg (averaged over both legs) the
absolute errors of mean stance % (points), step time (s) and step length (m, the mocap's leg length
times the error in leg lengths), and the RMSE of the mean knee and hip flexion curves (degrees).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from .angles import SIDE_PREFIX
from .events import KINDS, SIDES, GaitEvent
from .gait import CURVES, GaitAnalysis, analyse_poses
from .mocap_events import mocap_events, mocap_flexion
from .parameters import build_cycles, cadence_steps_per_min, mean_curves, side_summary

MATCH_WINDOW_S = 0.25  # an analysis event further than this from a mocap event is no match


@dataclass
class Reference:
    """Mocap events, cycles and curves of one trial."""

    events: list[GaitEvent]
    analysis: GaitAnalysis
    duration_s: float


def mocap_reference(motion_cam) -> Reference:
    """Events, cycles and parameters of a camera-frame :class:`~pftrack.motion3d.Motion3D`."""
    fps = motion_cam.fps
    evs = [GaitEvent(side=e["side"], kind=e["kind"], position=e["time_s"] * fps, time_s=e["time_s"],
                     confidence=1.0, segment=0) for e in mocap_events(motion_cam)]
    root = motion_cam.joint("root")
    leg = float(np.mean([np.median(np.linalg.norm(motion_cam.joint(f"{p}_hip") - motion_cam.joint(f"{p}_knee"), axis=1)
                                   + np.linalg.norm(motion_cam.joint(f"{p}_knee") - motion_cam.joint(f"{p}_ankle"),
                                                    axis=1)) for p in "lr"]))
    offsets = {s: (motion_cam.joint(f"{SIDE_PREFIX[s]}_ankle")[:, 0] - root[:, 0]) / leg for s in SIDES}
    series = {s: mocap_flexion(motion_cam, s) for s in SIDES}
    cycles = build_cycles(evs, fps, offsets, series)
    n = motion_cam.n_frames
    speed = float((root[-1, 0] - root[0, 0]) / leg / ((n - 1) / fps))
    g = GaitAnalysis(fps=fps, frames=n, first_frame=0, direction=1.0, leg_length=leg, stature_m=None,
                     runs=[(0, n)], events=evs, cycles=cycles, walking_speed_leg_per_s=speed,
                     labels_note="mocap", labels_source="as_labelled", series=series)
    return Reference(events=evs, analysis=g, duration_s=(n - 1) / fps)


def truth_table(motion_cam, fps: float):
    """The side-view true poses of a camera-frame motion at ``fps`` (metres, y down) as a PoseTable."""
    from ..posesio import PoseTable
    from ..sideview import resample_side, side_motion

    sm = resample_side(side_motion(motion_cam), fps)
    return PoseTable.from_angles(sm.angles, sm.root, sm.lengths, fps=fps)


def event_errors(ref: list[GaitEvent], est: list[GaitEvent], fps: float,
                 either_side: bool = False) -> dict[str, list[float]]:
    """Per kind, |time error| in frames at ``fps`` of each mocap event matched to the nearest estimate
    of its side (of either side with ``either_side``: blind to a left/right exchange) and kind within
    :data:`MATCH_WINDOW_S`; a mocap event without one counts as missed."""
    out: dict[str, list[float]] = {k: [] for k in KINDS}
    out["missed"] = []
    for e in ref:
        cands = [abs(x.time_s - e.time_s) for x in est
                 if (either_side or x.side == e.side) and x.kind == e.kind]
        d = min(cands) if cands else math.inf
        if d <= MATCH_WINDOW_S:
            out[e.kind].append(d * fps)
        else:
            out["missed"].append(e.time_s)
    return out


def _side_mean(f) -> float:
    v = [f(s) for s in SIDES]
    v = [x for x in v if math.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def compare(ref: Reference, g: GaitAnalysis, fps: float) -> dict:
    """The comparison row of an analysis against the mocap reference."""
    errs = event_errors(ref.events, g.events, fps)  # both start at time 0: frame 0 of the trial
    r_sum = {s: side_summary(ref.analysis.cycles, s) for s in SIDES}
    g_sum = {s: side_summary(g.cycles, s) for s in SIDES}
    rc, gc = cadence_steps_per_min(ref.analysis.cycles), cadence_steps_per_min(g.cycles)
    r_cur = {s: mean_curves(ref.analysis.cycles, s, CURVES) for s in SIDES}
    g_cur = {s: mean_curves(g.cycles, s, CURVES) for s in SIDES}

    def rmse(side, name):
        a, b = np.asarray(r_cur[side][name]["mean"], float), np.asarray(g_cur[side][name]["mean"], float)
        return float(np.sqrt(np.mean((a - b) ** 2))) if a.size and b.size else float("nan")

    def mae(v):
        return float(np.mean(v)) if v else float("nan")

    return {"heel_strike_mae_frames": mae(errs["heel_strike"]), "toe_off_mae_frames": mae(errs["toe_off"]),
            "events_matched": len(errs["heel_strike"]) + len(errs["toe_off"]),
            "events_missed": len(errs["missed"]),
            "events_missed_either_leg": len(event_errors(ref.events, g.events, fps, either_side=True)["missed"]),
            "cadence_mocap": rc, "cadence": gc,
            "cadence_error_pct": 100.0 * abs(gc - rc) / rc if rc > 0 else float("nan"),
            "stance_error_pts": _side_mean(lambda s: abs(g_sum[s]["stance_pct"] - r_sum[s]["stance_pct"])),
            "stance_mocap_pct": _side_mean(lambda s: r_sum[s]["stance_pct"]),
            "stride_time_error_s": _side_mean(lambda s: abs(g_sum[s]["stride_time_s"] - r_sum[s]["stride_time_s"])),
            "step_time_error_s": _side_mean(lambda s: abs(g_sum[s]["step_time_s"] - r_sum[s]["step_time_s"])),
            "step_length_error_m": _side_mean(lambda s: abs(g_sum[s]["step_length_leg"] - r_sum[s]["step_length_leg"])
                                              * ref.analysis.leg_length),
            "knee_rmse_deg": _side_mean(lambda s: rmse(s, "knee_flexion_deg")),
            "hip_rmse_deg": _side_mean(lambda s: rmse(s, "hip_flexion_deg"))}


def signed_errors(ref: list[GaitEvent], est: list[GaitEvent], kind: str) -> list[float]:
    """Signed time errors (estimate - mocap, seconds) of matched events of one kind (for calibration)."""
    out = []
    for e in ref:
        if e.kind != kind:
            continue
        c = [x.time_s - e.time_s for x in est if x.side == e.side and x.kind == kind]
        if c:
            d = min(c, key=abs)
            if abs(d) <= MATCH_WINDOW_S:
                out.append(d)
    return out


def _track_table(path: Path):
    """The poses, frame rate (None if unknown) and direction of a track folder or a poses file."""
    from ..posesio import read_poses_csv
    from .files import resolve_poses

    poses, run = resolve_poses(path)
    run = run or {}
    return read_poses_csv(poses), float(run.get("fps") or 0) or None, run.get("direction")


COLUMNS = [("heel_strike_mae_frames", "HS MAE (fr)", "{:.2f}"), ("toe_off_mae_frames", "TO MAE (fr)", "{:.2f}"),
           ("events_missed", "missed", "{:d}"), ("events_missed_either_leg", "missed (either leg)", "{:d}"), ("cadence_error_pct", "cadence err %", "{:.2f}"),
           ("stance_error_pts", "stance err (pts)", "{:.2f}"), ("step_time_error_s", "step time err (s)", "{:.3f}"),
           ("step_length_error_m", "step length err (m)", "{:.3f}"), ("knee_rmse_deg", "knee RMSE (°)", "{:.2f}"),
           ("hip_rmse_deg", "hip RMSE (°)", "{:.2f}")]


def format_table(rows: list[dict]) -> str:
    """A Markdown table of comparison rows (with a mean row per kind)."""
    head = "| trial | poses | " + " | ".join(c[1] for c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]

    def cell(fmt, v):
        if isinstance(v, float) and not math.isfinite(v):
            return "n/a"
        return fmt.format(int(v)) if fmt == "{:d}" else fmt.format(v)

    for kind in ("truth", "track"):
        rs = [r for r in rows if r["poses"] == kind]
        for r in rs:
            lines.append(f"| {r['trial']} | {kind} | " + " | ".join(cell(f, r[k]) for k, _, f in COLUMNS) + " |")
        if len(rs) > 1:
            mean = {k: (int(sum(r[k] for r in rs)) if f == "{:d}" else float(np.nanmean([r[k] for r in rs])))
                    for k, _, f in COLUMNS}
            lines.append(f"| **mean of {len(rs)}** | {kind} | "
                         + " | ".join(cell(f, mean[k]) for k, _, f in COLUMNS) + " |")
    return "\n".join(lines)


def run_validation(mocap: list[str], trials: list[str] | None, fps: float, tracks: dict[str, str],
                   lags_pct: tuple[float, float] | None = None) -> list[dict]:
    """Comparison rows: the truth of each trial (and each given track) against the trial's mocap."""
    from ..mocap.load import find_trials
    from ..sideview import to_camera

    found = {t.trial: t for folder in mocap for t in find_trials(folder)}
    names = trials or sorted(found)
    unknown = [n for n in list(names) + list(tracks) if n not in found]
    if unknown:
        raise PftrackError(f"trial(s) {', '.join(unknown)} not in {', '.join(mocap)}")
    rows = []
    for name in names:
        cam = to_camera(found[name].load())
        ref = mocap_reference(cam)
        g = analyse_poses(truth_table(cam, fps), fps, direction="ltr", lags_pct=lags_pct)
        row = {"trial": name, "poses": "truth", "fps": fps} | compare(ref, g, fps)
        row["heel_strike_bias_s"] = float(np.mean(signed_errors(ref.events, g.events, "heel_strike") or [np.nan]))
        row["toe_off_bias_s"] = float(np.mean(signed_errors(ref.events, g.events, "toe_off") or [np.nan]))
        row["stride_s"] = float(np.mean([c.stride_time_s for c in ref.analysis.cycles] or [np.nan]))
        rows.append(row)
        if name in tracks:
            table, tfps, direction = _track_table(Path(tracks[name]))
            tfps = tfps or fps
            gt = analyse_poses(table, tfps, direction=direction, lags_pct=lags_pct)
            rows.append({"trial": name, "poses": "track", "fps": tfps} | compare(ref, gt, tfps))
    return rows


def calibration_line(rows: list[dict], lags_pct: tuple[float, float] | None) -> str:
    """The heel-strike / toe-off corrections (% of stride) that cancel the truth rows' mean signed bias."""
    from . import events as ev

    base = lags_pct or (ev.HEEL_STRIKE_LAG_PCT, ev.TOE_OFF_LAG_PCT)
    truth = [r for r in rows if r["poses"] == "truth"]
    out = []
    for k, key in enumerate(("heel_strike_bias_s", "toe_off_bias_s")):
        v = [100.0 * r[key] / r["stride_s"] for r in truth if math.isfinite(r[key]) and math.isfinite(r["stride_s"])]
        out.append(base[k] - float(np.mean(v)) if v else float("nan"))
    return (f"calibration over {len(truth)} truth rows: heel strike lag {out[0]:.2f} % of stride, "
            f"toe off lag {out[1]:.2f} % of stride")


def main(argv: list[str] | None = None) -> int:
    """``python -m pftrack.analysis.validate``: print the table (and write JSON with ``--json``)."""
    p = argparse.ArgumentParser(prog="python -m pftrack.analysis.validate",
                                description="Gait analysis of true poses and tracks against mocap foot contacts.")
    p.add_argument("--mocap", nargs="+", required=True, metavar="DIR", help="mocap folders (trials.csv)")
    p.add_argument("--trials", nargs="+", metavar="TRIAL", help="trials (default: all)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the analysed true poses (default 30)")
    p.add_argument("--track", nargs="+", default=[], metavar="TRIAL=DIR",
                   help="`pftrack track` output folders of rendered trials (poses.csv, run.json), or poses files "
                        "(e.g. the render's truth.csv)")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    p.add_argument("--lags", nargs=2, type=float, metavar=("HS", "TO"),
                   help="heel-strike and toe-off timing corrections, %% of stride (default: the shipped ones)")
    p.add_argument("--calibrate", action="store_true",
                   help="also print the corrections that would cancel the truth rows' mean timing bias")
    args = p.parse_args(argv)
    try:
        tracks = dict(t.split("=", 1) for t in args.track)
    except ValueError:
        print("validate: error: --track takes TRIAL=DIR", file=sys.stderr)
        return 2
    try:
        rows = run_validation(args.mocap, args.trials, args.fps, tracks,
                              lags_pct=tuple(args.lags) if args.lags else None)
    except PftrackError as e:
        print(f"validate: error: {e}", file=sys.stderr)
        return 2
    print(format_table(rows))
    if args.calibrate:
        print(calibration_line(rows, tuple(args.lags) if args.lags else None))
    if args.json:
        from ..fileio import write_text_atomic

        write_text_atomic(args.json, json.dumps(rows, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
