"""How well the track-level labelling decision finds an exchange cut into true tracks.

``python -m pftrack.bench.labels --mocap ../shared/data/cmu ../shared/data/cmu-more [--trials ...]
[--walks 4] [--noise 0 1.5 3] [--cuts 23 51] [--fps 30]``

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

import numpy as np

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


def run_labels_benchmark(tracks, noise=(0.0, 1.5, 3.0), cuts=(23, 51), fps: float = 30.0,
                         tolerance: int = 2, seed: int = 1, out=print) -> dict:
    """Per case (no exchange, legs, arms or both exchanged from a cut on), the tracks whose exchange
    (or its absence) each decision found.

    Returns ``{"cases": {case: n}, "found": {decision: {case: n}}}`` with the decisions ``joint``
    (:func:`~pftrack.track.labels.joint_labels`, the tracker's for the deformable model; both groups
    within ``tolerance`` frames) and ``legs_only`` (:func:`~pftrack.track.labels.consistent_labels`
    on the legs, the cardboard model's; cases without an arms' exchange).
    """
    from ..track.labels import consistent_labels, joint_labels, relabel

    rng = np.random.default_rng(seed)
    cases = {c: 0 for c in CASES}
    found = {"joint": dict.fromkeys(CASES, 0), "legs_only": {"none": 0, "legs": 0}}
    for truth in tracks:
        for sd in noise:
            for case, (legs, arms) in CASES.items():
                for cut in ((None,) if case == "none" else cuts):
                    cases[case] += 1
                    s = truth + rng.normal(0, sd, truth.shape) * (np.arange(truth.shape[1]) < 14)
                    want = np.zeros(len(s), bool)
                    if cut is not None:
                        s[cut:] = relabel(s[cut:], legs=legs, arms=arms)
                        want[cut:] = True
                    got_legs, got_arms = joint_labels(s, fps=fps)
                    found["joint"][case] += int(np.sum(got_legs != (want & legs)) <= tolerance
                                                and np.sum(got_arms != (want & arms)) <= tolerance)
                    if case in found["legs_only"]:
                        found["legs_only"][case] += int(
                            np.sum(consistent_labels(s, "legs", fps=fps) != want) <= tolerance)
    for decision, per_case in found.items():
        out(f"{decision}: " + ", ".join(f"{c} {k} of {cases[c]}" for c, k in per_case.items())
            + f" (noise {', '.join(f'{x:g}' for x in noise)} deg, cuts {', '.join(map(str, cuts))})")
    return {"cases": cases, "found": found}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.bench.labels", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="*", default=[], help="mocap folder(s) holding --trials")
    ap.add_argument("--trials", nargs="*", default=list(DEFAULT_TRIALS))
    ap.add_argument("--walks", type=int, default=4, help="gait-model walks added to the trials")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 1.5, 3.0], help="angle noise sd (deg)")
    ap.add_argument("--cuts", type=int, nargs="+", default=[23, 51], help="frames where the exchange starts")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--frames", type=int, default=100)
    a = ap.parse_args(argv)
    tracks = true_tracks(a.mocap, a.trials, a.walks, a.fps, a.frames)
    run_labels_benchmark(tracks, a.noise, a.cuts, a.fps)
    return 0


if __name__ == "__main__":
    sys.exit(main())
