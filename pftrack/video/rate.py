"""The frame rate of a walk from its gait period, for inputs whose rate nothing gave.

Gait datasets of aligned silhouettes often drop the rate (and keep every n-th
frame). A walk's stride takes about the same time for most adults, so the stride
period counted in frames gives the rate up to that spread: ``fps = stride_frames /
stride_s``. The stride period is the autocorrelation peak of the thighs'
difference (left minus right thigh angle: one cycle per stride); ``STRIDE_S`` and
its range are the median and the 10th–90th percentiles of the stride time of the
CMU trials of subjects 07 and 35 (``python -m pftrack.video.rate --mocap
../shared/data/cmu``), and the error is checked on subject 39 (docs/video_tracking.md).
It is a hint for ``--fps``, never used silently.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..pose import BONE_INDEX

#: Stride time (s): median and 10th-90th percentile range over the 29 CMU trials of subjects 07 and 35
#: (2026-12-19; per subject: ``python -m pftrack.video.rate --mocap ../shared/data/cmu``). Subject 39,
#: held out, walks faster (1.05 s): the estimate is then 8 % high (docs/video_tracking.md).
STRIDE_S = 1.13
STRIDE_RANGE_S = (1.07, 1.20)
MIN_STRIDES = 1.5      # a period needs at least this many strides in the signal


def stride_frames(angles: np.ndarray) -> float | None:
    """Stride period in frames from (F, >=6) bone angles, or None when no period shows.

    The signal is the left-minus-right thigh angle with its mean removed (NaN frames
    filled by interpolation); the period is the first autocorrelation peak above 0.3
    after the first zero crossing, refined to a fraction of a frame by a parabola.
    """
    a = np.asarray(angles, float)
    x = a[:, BONE_INDEX["l_thigh"]] - a[:, BONE_INDEX["r_thigh"]]
    ok = np.isfinite(x)
    if ok.sum() < 8:
        return None
    t = np.arange(len(x))
    x = np.interp(t, t[ok], x[ok])
    x = x - x.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    if ac[0] <= 0:
        return None
    ac = ac / ac[0] * n / (n - np.arange(n))          # unbiased: each lag over its own overlap
    below = np.flatnonzero(ac < 0)
    if len(below) == 0:
        return None
    start = int(below[0])
    stop = int(n / MIN_STRIDES)
    for k in range(max(start, 1), min(stop, n - 1)):
        if ac[k] >= ac[k - 1] and ac[k] >= ac[k + 1] and ac[k] > 0.3:
            d = ac[k - 1] - 2 * ac[k] + ac[k + 1]
            return float(k + (0.5 * (ac[k - 1] - ac[k + 1]) / d if d < 0 else 0.0))
    return None


def rate_from_gait(angles: np.ndarray) -> dict | None:
    """The frame rate the gait period suggests: ``{stride_frames, fps, fps_range}`` or None."""
    p = stride_frames(angles)
    if p is None:
        return None
    return {"stride_frames": round(p, 2), "fps": round(p / STRIDE_S, 1),
            "fps_range": [round(p / STRIDE_RANGE_S[1], 1), round(p / STRIDE_RANGE_S[0], 1)],
            "assumed_stride_s": STRIDE_S}


def _survey(folders, fps: float = 30.0):
    """Per trial: subject, true stride time (s) from the side-view truth at ``fps``."""
    from ..mocap.load import find_trials
    from ..sideview import resample_side, side_motion, to_camera

    rows = []
    for folder in folders:
        for trial in find_trials(folder):
            m = resample_side(side_motion(to_camera(trial.load())), fps)
            p = stride_frames(m.angles)
            rows.append((trial.trial, trial.subject, None if p is None else p / fps))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pftrack.video.rate", description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", nargs="+", required=True)
    ap.add_argument("--fps", type=float, nargs="+", default=[30.0, 60.0, 120.0],
                    help="rates to resample the trials to and estimate back")
    a = ap.parse_args(argv)
    for fps in a.fps:
        rows = _survey(a.mocap, fps)
        by_subject: dict = {}
        for _, subj, s in rows:
            if s is not None:
                by_subject.setdefault(subj, []).append(s)
        for subj, st in sorted(by_subject.items()):
            st = np.array(st)
            est = fps * STRIDE_S / st                           # the rate the default stride time would give
            err = 100 * (est - fps) / fps
            print(f"{fps:5.0f} fps subject {subj}: {len(st)} trials, stride {np.median(st):.3f} s "
                  f"(10-90 % {np.percentile(st, 10):.3f}-{np.percentile(st, 90):.3f}); estimated rate error "
                  f"median {np.median(err):+.1f} %, |error| max {np.abs(err).max():.1f} %")
        missing = [t for t, _, s in rows if s is None]
        if missing:
            print(f"{fps:5.0f} fps: no period in {', '.join(missing)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
