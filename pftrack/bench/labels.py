"""How well the track-level labelling decision finds an exchange cut into true tracks.

``python -m pftrack.bench.labels --mocap ../shared/data/cmu ../shared/data/cmu-more [--trials ...]
[--walks 4] [--noise 0 1.5 3] [--cuts 23 51] [--at-crossings] [--stall W] [--fps 30]``;
``python -m pftrack.bench.labels --results RESULTS.json ...`` decides the labels of an experiment's
stored tracks again with this code (:func:`rescore_results`).

Each true track (CMU trials projected to the side view, and walks sampled from the embedded
gait model) gets i.i.d. noise on its angles and, from a cut frame on, the labels of the legs,
the arms or both exchanged (or no exchange). The tracker's decision
(:func:`pftrack.track.labels.joint_labels`) must find the frames to exchange back; a case
counts as found when at most ``tolerance`` frames of each group are decided otherwise (at a
crossing both labellings agree, so the exact frame is moot). The legs-only decision
(:func:`pftrack.track.labels.consistent_labels`) is scored beside it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..pose import BONE_INDEX

DEFAULT_TRIALS = ("07_01", "35_05", "39_03", "39_10", "35_30", "07_11")


def true_tracks(mocap, trials, walks: int, fps: float, frames: int) -> list[np.ndarray]:
    """(F, 16) true states of the trials (rendered with the average male body) and of sampled walks."""
    from ..evaluation.sequences import render_validation_sequence
    from ..gait.model import load_default_gait_model
    from ..gait.sample import sample_walk
    from ..mocap.load import find_trials
    from ..render.shapes import default_shapes
    from ..sideview import to_camera

    shape = default_shapes()[0]
    found = {t.trial: t for folder in mocap for t in find_trials(folder)}
    out = [render_validation_sequence(to_camera(found[n].load()), shape, fps, n_frames=frames).truth
           for n in trials if n in found]
    model = load_default_gait_model()
    for k in range(walks):
        walk = sample_walk(model, frames, fps, np.random.default_rng([7, k]))
        out.append(render_validation_sequence(walk, shape, fps, height_px=100).truth)
    return out


CASES = {"none": (False, False), "legs": (True, False), "arms": (False, True), "both": (True, True)}


def nearest_crossing(truth: np.ndarray, frame: int) -> int:
    """The first frame after the true thighs' crossing nearest ``frame``: an exchange from there on is a bounce."""
    d = truth[:, BONE_INDEX["l_thigh"]] - truth[:, BONE_INDEX["r_thigh"]]
    after = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1])) + 1
    return int(after[np.argmin(np.abs(after - frame))]) if len(after) else int(frame)


def stall_legs(states: np.ndarray, frame: int, half_width: int) -> np.ndarray:
    """A copy with the legs held together over ``frame - half_width .. frame + half_width - 1``, as a tracker
    whose legs stalled at a crossing: each pair at its mean, half a degree apart on the side of the frames before."""
    from ..track.labels import GROUPS

    s = np.array(states, float)
    span = slice(max(0, frame - half_width), frame + half_width)
    for left, right in GROUPS["legs"][:2]:
        i, j = BONE_INDEX[left], BONE_INDEX[right]
        mid = 0.5 * (s[span, i] + s[span, j])
        side = np.sign(s[span.start - 1, i] - s[span.start - 1, j]) if span.start > 0 else 1.0
        s[span, i], s[span, j] = mid + 0.5 * side, mid - 0.5 * side
    return s


def run_labels_benchmark(tracks, noise=(0.0, 1.5, 3.0), cuts=(23, 51), fps: float = 30.0,
                         tolerance: int = 2, seed: int = 1, at_crossings: bool = False, stall: int = 0,
                         out=print) -> dict:
    """Per case (no exchange, legs, arms or both exchanged from a cut on), the tracks whose exchange
    (or its absence) each decision found.

    Returns ``{"cases": {case: n}, "found": {decision: {case: n}}}`` with the decisions ``joint``
    (:func:`~pftrack.track.labels.joint_labels`, the tracker's for the deformable model; both groups
    within ``tolerance`` frames) and ``legs_only`` (:func:`~pftrack.track.labels.consistent_labels`
    on the legs, the cardboard model's; cases without an arms' exchange). With ``at_crossings`` each cut
    moves to the first frame after the true thighs' crossing nearest it (:func:`nearest_crossing`), so
    that an exchange of the legs leaves no jump, only a bounce; ``stall`` > 0 (which implies it) also holds
    the legs together for ``stall`` frames either side of the crossing (:func:`stall_legs`), the bounce of a
    tracker that did not see the legs cross.
    """
    from ..track.labels import consistent_labels, joint_labels, relabel

    rng = np.random.default_rng(seed)
    cases = {c: 0 for c in CASES}
    found = {"joint": dict.fromkeys(CASES, 0), "legs_only": {"none": 0, "legs": 0}}
    for truth in tracks:
        for sd in noise:
            for case, (legs, arms) in CASES.items():
                for cut in ((None,) if case == "none" else
                            [nearest_crossing(truth, c) if at_crossings or stall else c for c in cuts]):
                    cases[case] += 1
                    s = truth + rng.normal(0, sd, truth.shape) * (np.arange(truth.shape[1]) < 14)
                    want = np.zeros(len(s), bool)
                    if cut is not None:
                        s[cut:] = relabel(s[cut:], legs=legs, arms=arms)
                        want[cut:] = True
                        if stall and legs:
                            s = stall_legs(s, cut, stall)
                    got_legs, got_arms = joint_labels(s, fps=fps)
                    found["joint"][case] += int(np.sum(got_legs != (want & legs)) <= tolerance
                                                and np.sum(got_arms != (want & arms)) <= tolerance)
                    if case in found["legs_only"]:
                        found["legs_only"][case] += int(
                            np.sum(consistent_labels(s, "legs", fps=fps) != want) <= tolerance)
    for decision, per_case in found.items():
        out(f"{decision}: " + ", ".join(f"{c} {k} of {cases[c]}" for c, k in per_case.items())
            + f" (noise {', '.join(f'{x:g}' for x in noise)} deg, cuts {', '.join(map(str, cuts))}"
            + (f" moved to the crossings, legs stalled {stall} frames)" if stall else
               " moved to the crossings)" if at_crossings else ")"))
    return {"cases": cases, "found": found}


def rescore_results(path, out=print) -> dict:
    """The track-level decision of this code run again on the tracks of an experiment's ``results.json``.

    The stored tracks already carry the decision of the code that made them; the labels step runs
    after the last frame and changes nothing in the search, so deciding again equals tracking again
    with this code. Per condition, the three figures (means over the sequences) as stored and after,
    and the sequences that changed.

    Returns
    -------
    dict
        ``{condition: {"before": (jae, best, exchanged), "after": (...), "changed": [names]}}``
    """
    import json

    from ..evaluation.metrics import label_errors
    from ..track.labels import joint_labels, relabel_track

    res = json.loads(Path(path).read_text())
    fps = float(res["config"]["fps"])
    rows: dict = {}
    for seq in res["sequences"]:
        truth = np.asarray(seq["truth_joint_angles"], float)
        for cond, r in seq["results"].items():
            track = np.asarray(r["joint_angles"], float)
            new = label_errors(relabel_track(track, *joint_labels(track, fps=fps))[2:], truth[2:])
            row = rows.setdefault(cond, {"before": [], "after": [], "changed": []})
            # After the two given frames, as the protocol's figures.
            row["before"].append((r["jae_deg"], r["jae_relabelled_deg"], r["frames_exchanged"]))
            row["after"].append((new.jae_deg, new.jae_relabelled_deg, new.frames_exchanged))
            if not np.allclose(row["before"][-1], row["after"][-1], atol=5e-3):
                row["changed"].append(seq["name"])
    for cond, row in rows.items():
        row["before"], row["after"] = (tuple(np.mean(row[k], axis=0).tolist()) for k in ("before", "after"))
        out(f"{path} {cond}: " + " -> ".join(f"{a:.2f} / {b:.2f} / {100 * c:.1f} %" for a, b, c in
                                             (row["before"], row["after"]))
            + f" (as labelled / best labelling / frames exchanged; changed: {', '.join(row['changed']) or 'none'})")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.labels", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="*", default=[], help="mocap folder(s) holding --trials")
    ap.add_argument("--trials", nargs="*", default=list(DEFAULT_TRIALS))
    ap.add_argument("--walks", type=int, default=4, help="gait-model walks added to the trials")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 1.5, 3.0], help="angle noise sd (deg)")
    ap.add_argument("--cuts", type=int, nargs="+", default=[23, 51], help="frames where the exchange starts")
    ap.add_argument("--at-crossings", action="store_true",
                    help="move each cut to the true thighs' nearest crossing (an exchange that leaves a bounce)")
    ap.add_argument("--stall", type=int, default=0, metavar="W",
                    help="also hold the legs together W frames either side of the crossing (implies --at-crossings)")
    ap.add_argument("--results", nargs="+", metavar="RESULTS_JSON",
                    help="instead: run this code's decision again on the tracks of experiment results")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--frames", type=int, default=100)
    a = ap.parse_args(argv)
    if a.results:
        for path in a.results:
            rescore_results(path)
        return 0
    tracks = true_tracks(a.mocap, a.trials, a.walks, a.fps, a.frames)
    run_labels_benchmark(tracks, a.noise, a.cuts, a.fps, at_crossings=a.at_crossings, stall=a.stall)
    return 0


if __name__ == "__main__":
    sys.exit(main())
