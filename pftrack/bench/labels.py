"""How well the track-level labelling decision finds an exchange cut into true tracks.

``python -m pftrack.bench.labels --mocap ../shared/data/cmu ../shared/data/cmu-more [--trials ...]
[--walks 4] [--noise 0 1.5 3] [--cuts 23 51] [--fps 30]``

Each true track (CMU trials projected to the side view, and walks sampled from the embedded
gait model) gets i.i.d. noise on its angles and, from a cut frame on, the labels of one limb
group exchanged (or no exchange). :func:`pftrack.track.labels.consistent_labels` must
find the frames to exchange back; a case counts as found when at most ``tolerance`` frames
are decided otherwise (at a crossing both labellings agree, so the exact frame is moot).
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


def run_labels_benchmark(tracks, noise=(0.0, 1.5, 3.0), cuts=(23, 51), fps: float = 30.0,
                         tolerance: int = 2, seed: int = 1, out=print) -> dict:
    """Per limb group, the cases whose exchange (or its absence) was found."""
    from ..track.labels import GROUPS, consistent_labels, coupled_arm_labels, relabel

    rng = np.random.default_rng(seed)
    found = {g: 0 for g in GROUPS} | {"arms_coupling": 0}
    n = 0
    for truth in tracks:
        for sd in noise:
            for cut in (None, *cuts):
                n += 1
                for g in GROUPS:
                    s = truth + rng.normal(0, sd, truth.shape) * (np.arange(truth.shape[1]) < 14)
                    want = np.zeros(len(s), bool)
                    if cut is not None:
                        s[cut:] = relabel(s[cut:], **{g: True})
                        want[cut:] = True
                    found[g] += int(np.sum(consistent_labels(s, g, fps=fps) != want) <= tolerance)
                    if g == "arms":     # the tracker's arm decision: their coupling to the legs
                        found["arms_coupling"] += int(np.sum(coupled_arm_labels(s) != want) <= tolerance)
    for g in found:
        out(f"{g}: exchange found (or correctly none) in {found[g]} of {n} cases "
            f"(noise {', '.join(f'{x:g}' for x in noise)} deg, cuts {', '.join(map(str, cuts))} and none)")
    return {"cases": n, "found": found}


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
