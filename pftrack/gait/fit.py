"""Fitting the generative gait model to camera-frame walking trials.

Per trial: gait cycles and phase (:mod:`pftrack.gait.phase`), speed and
cadence over the complete cycles, and a least-squares Fourier fit of every
channel over the phase. Across trials: the coefficient vectors' mean, their
linear dependence on speed, and the leading principal components of what the
speed does not explain. See ``docs/gait_model.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..angles import wrap_deg
from ..errors import PftrackError
from ..motion3d import RENDER_JOINT_INDEX, Motion3D, segment_lengths
from ..pose import BONE_INDEX
from ..sideview import side_motion, to_camera
from .model import CHANNELS, N_ANGLE_CHANNELS, GaitModel, fourier_basis
from .phase import GaitCycles, detect_cycles, upward_crossings
from .sample import sample_walk

DEFAULT_HARMONICS = 5
DEFAULT_COMPONENTS = 3
# Kernel width (in component standard deviations) of the style distribution
# around each trial's PC scores. Half Silverman's rule for 3 dimensions and
# ~30 trials: the trials form one tight cluster per subject, and a wider
# kernel would fill the gap between (and beyond) the subjects with gaits that
# belong to neither.
BANDWIDTH = 0.3
_EXTRA_SEGMENTS = (("l_ankle", "l_toe"), ("r_ankle", "r_toe"),
                   ("l_wrist", "l_hand"), ("r_wrist", "r_hand"))
_J = RENDER_JOINT_INDEX


@dataclass
class TrialChannels:
    """One trial reduced to the model's channels.

    Attributes
    ----------
    values : (F, C) float array
        Channel values (``CHANNELS``); angles unwrapped in time.
    cycles : GaitCycles
    speed : float
        Forward root speed over the complete cycles, m/s.
    fps : float
    name : str
    """

    values: np.ndarray
    cycles: GaitCycles
    speed: float
    fps: float
    name: str


def trial_channels(motion_cam: Motion3D) -> TrialChannels:
    """Channels, cycles and speed of one camera-frame walk.

    Parameters
    ----------
    motion_cam : Motion3D
        Side camera frame (:func:`pftrack.sideview.to_camera`): X forward,
        Y up, floor at Y = 0.
    """
    side = side_motion(motion_cam)
    pos = motion_cam.positions
    extra = []
    for parent, child in _EXTRA_SEGMENTS:
        d = pos[:, _J[child], :2] - pos[:, _J[parent], :2]
        # Down-resting convention with image y down (= -Y): atan2(dx, dy_down).
        extra.append(np.rad2deg(np.arctan2(d[:, 0], -d[:, 1])))
    angles = np.concatenate([side.angles, np.stack(extra, axis=1)], axis=1)
    # Unwrap in time, then move each channel's mean into (-180, 180], so the
    # Fourier fit sees a continuous curve and trials agree on the 360 offset.
    un = np.unwrap(angles, period=360.0, axis=0)
    un -= (un.mean(axis=0) - wrap_deg(un.mean(axis=0)))

    cyc = detect_cycles(side.angles[:, 2], side.angles[:, 4], motion_cam.fps,
                        name=motion_cam.name)
    t = np.arange(motion_cam.n_frames) / motion_cam.fps
    x = pos[:, _J["root"], 0]
    x0, x1 = np.interp([cyc.starts[0], cyc.starts[-1]], t, x)
    # Distance over whole cycles: the within-cycle surge does not bias it.
    speed = float((x1 - x0) / (cyc.starts[-1] - cyc.starts[0]))
    if not speed > 0:
        raise PftrackError(f"{motion_cam.name or 'motion'}: the root does not move toward +x "
                           f"(speed {speed:.3f} m/s); is the motion in the camera frame?")
    surge = x - (x0 + speed * (t - cyc.starts[0]))
    inside = (t >= cyc.starts[0]) & (t <= cyc.starts[-1])
    surge -= surge[inside].mean()
    height = pos[:, _J["root"], 1]
    values = np.concatenate([un, 100.0 * height[:, None], 100.0 * surge[:, None]], axis=1)
    return TrialChannels(values=values, cycles=cyc, speed=speed, fps=motion_cam.fps,
                         name=motion_cam.name)


def fit_fourier(phase, values, n_harmonics: int) -> np.ndarray:
    """Least-squares Fourier coefficients of ``values`` over ``phase``.

    Parameters
    ----------
    phase : (N,) array_like
        Phase (any real; only its fractional part matters).
    values : (N, C) array_like
    n_harmonics : int

    Returns
    -------
    numpy.ndarray
        (C, 2K+1) coefficients, layout of :func:`pftrack.gait.model.fourier_basis`.
    """
    A = fourier_basis(phase, n_harmonics)
    if A.shape[0] < A.shape[1]:
        raise PftrackError(f"{A.shape[0]} samples cannot determine {A.shape[1]} Fourier "
                           f"coefficients; use fewer harmonics or longer trials")
    coef, *_ = np.linalg.lstsq(A, np.asarray(values, float), rcond=None)
    return coef.T


def harmonic_errors(trials: list[TrialChannels], ks=range(1, 10)) -> dict[int, float]:
    """Held-out RMS error (degrees, angle channels) of per-trial Fourier fits.

    Leave-one-cycle-out: each complete cycle of each trial is predicted from
    a fit to the rest of its trial. The error falls while harmonics add real
    shape and rises once they fit cycle-to-cycle noise.

    Returns
    -------
    dict
        K -> RMS error in degrees over all held-out frames and angle channels.
    """
    out = {}
    for k in ks:
        sq, n = 0.0, 0
        for tr in trials:
            cyc = tr.cycles.cycles
            for c in range(tr.cycles.n_complete):
                test = (cyc >= c) & (cyc < c + 1)
                coef = fit_fourier(cyc[~test], tr.values[~test, :N_ANGLE_CHANNELS], k)
                pred = fourier_basis(cyc[test], k) @ coef.T
                r = tr.values[test, :N_ANGLE_CHANNELS] - pred
                sq += float(np.sum(r * r))
                n += r.size
        out[int(k)] = float(np.sqrt(sq / n))
    return out


def choose_harmonics(errors: dict[int, float], tolerance: float = 0.02) -> int:
    """Smallest K whose held-out error is within ``tolerance`` (relative) of the best."""
    best = min(errors.values())
    return min(k for k, e in errors.items() if e <= best * (1.0 + tolerance))


def _noise_stats(trials, coefs, n_harmonics):
    """Pooled residual std per channel and the residuals' correlation time (s)."""
    sq = np.zeros(len(CHANNELS))
    n = 0
    taus = []
    for tr, th in zip(trials, coefs):
        r = tr.values - fourier_basis(tr.cycles.cycles, n_harmonics) @ th.T
        sq += np.sum(r * r, axis=0)
        n += len(r)
        rho = np.sum(r[1:] * r[:-1], axis=0) / np.maximum(np.sum(r * r, axis=0), 1e-12)
        rho = rho[:N_ANGLE_CHANNELS]
        rho = rho[(rho > 0.0) & (rho < 1.0)]
        taus.extend(list(-1.0 / (tr.fps * np.log(rho))))
    tau = float(np.median(taus)) if taus else 0.05
    return np.sqrt(sq / n), tau


def _subject(motion: Motion3D) -> str:
    """Subject id: ``meta['subject']`` (the mocap loader's), else the CMU-style name prefix."""
    subj = motion.meta.get("subject")
    if subj:
        return str(subj)
    return motion.name.split("_")[0] if "_" in motion.name else ""


def _within_subject_slope(y: np.ndarray, speeds: np.ndarray, groups: list[str]) -> np.ndarray:
    """Least-squares slope of ``y`` (N, D) on speed with one intercept per subject.

    Pooled across subjects the slope would also absorb how a fast-walking
    subject differs from a slow one (CMU: subject 07 walks faster and swings
    the thighs ~20 deg more than subject 35 at any speed); within subjects it
    measures only what changing speed does to one person's gait.
    """
    names = sorted(set(groups))
    onehot = np.array([[g == n for n in names] for g in groups], dtype=float)
    X = np.concatenate([onehot, (speeds - speeds.mean())[:, None]], axis=1)
    if np.linalg.matrix_rank(X) < X.shape[1]:
        # No subject walks at two speeds: only the pooled slope is estimable.
        X = np.stack([np.ones(len(speeds)), speeds - speeds.mean()], axis=1)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    return beta[-1]


def fit_gait_model(motions_cam: list[Motion3D], n_harmonics: int | None = None,
                   n_components: int = DEFAULT_COMPONENTS) -> GaitModel:
    """Fit the generative gait model to camera-frame walks.

    Parameters
    ----------
    motions_cam : list of Motion3D
        Walks in the side camera frame (:func:`pftrack.sideview.to_camera`),
        each at least one full gait cycle long.
    n_harmonics : int, optional
        Harmonics K per channel; chosen by leave-one-cycle-out error
        (:func:`harmonic_errors`, :func:`choose_harmonics`) when omitted.
    n_components : int
        Principal components of the across-trial variation to keep (capped at
        the number of trials minus two).

    Returns
    -------
    GaitModel

    Raises
    ------
    PftrackError
        Fewer than three trials, or a trial without a complete gait cycle.
    """
    if len(motions_cam) < 3:
        raise PftrackError(f"fitting a gait model needs at least 3 walking trials, got "
                           f"{len(motions_cam)}")
    trials = [trial_channels(m) for m in motions_cam]
    errors = harmonic_errors(trials)
    K = choose_harmonics(errors) if n_harmonics is None else int(n_harmonics)
    coefs = np.stack([fit_fourier(tr.cycles.cycles, tr.values, K) for tr in trials])
    speeds = np.array([tr.speed for tr in trials])
    cadences = np.array([tr.cycles.cadence for tr in trials])
    N = len(trials)

    s_ref = float(speeds.mean())
    groups = [_subject(m) for m in motions_cam]
    flat = coefs.reshape(N, -1)
    slope = _within_subject_slope(flat, speeds, groups)
    mean = np.mean(flat - np.outer(speeds - s_ref, slope), axis=0)
    # What the speed does not explain, subjects' differences included: the PCs
    # carry personal style, the slope only how one person changes with speed.
    resid = flat - mean - np.outer(speeds - s_ref, slope)
    _, S, Vt = np.linalg.svd(resid, full_matrices=False)
    R = max(0, min(int(n_components), N - 2))
    scale = S[:R] / np.sqrt(N - 2)  # two regression parameters used per element
    components = (scale[:, None] * Vt[:R]).reshape((R,) + coefs.shape[1:])
    explained = (S ** 2 / np.sum(S ** 2))[:R] if np.sum(S ** 2) > 0 else np.zeros(R)
    scores = resid @ Vt[:R].T / np.where(scale > 0, scale, 1.0)

    c_slope = float(_within_subject_slope(cadences[:, None], speeds, groups)[0])
    c_mean = float(np.mean(cadences - c_slope * (speeds - s_ref)))
    cb = (c_slope, c_mean - c_slope * s_ref)
    c_res = cadences - np.polyval(cb, speeds)
    c_std = float(np.sqrt(np.sum(c_res ** 2) / max(N - 2, 1)))
    noise_std, tau = _noise_stats(trials, coefs, K)

    seg = np.mean([np.median(segment_lengths(m), axis=0) for m in motions_cam], axis=0)
    bl2 = np.mean([side_motion(m).lengths for m in motions_cam], axis=0)
    hip_hw = np.mean([np.median(m.joint("r_hip")[:, 2] - m.joint("l_hip")[:, 2]) / 2
                      for m in motions_cam])
    sh_hw = np.mean([np.median(m.joint("r_shoulder")[:, 2] - m.joint("l_shoulder")[:, 2]) / 2
                     for m in motions_cam])
    if not (hip_hw > 0 and sh_hw > 0):
        raise PftrackError("the right hip/shoulder is not on the camera side (Z > 0) in the "
                           "trials; pass camera-frame motions (pftrack.sideview.to_camera)")

    fit_rms = float(np.sqrt(np.mean(np.concatenate([
        (tr.values - fourier_basis(tr.cycles.cycles, K) @ th.T)[:, :N_ANGLE_CHANNELS].ravel()
        for tr, th in zip(trials, coefs)]) ** 2)))
    meta = {
        "source": "fit_gait_model",
        "trials": [tr.name for tr in trials],
        "subjects": sorted(set(groups)),
        "n_trials": N,
        "held_out_rms_deg": {str(k): round(e, 3) for k, e in errors.items()},
        "fit_rms_deg": round(fit_rms, 3),
        "variance_explained": [round(float(v), 3) for v in explained],
        "trial_speed_range": [round(float(speeds.min()), 3), round(float(speeds.max()), 3)],
        "trial_cadence_range": [round(float(cadences.min()), 3), round(float(cadences.max()), 3)],
    }
    return GaitModel(
        n_harmonics=K, channels=CHANNELS,
        mean=mean.reshape(coefs.shape[1:]), speed_slope=slope.reshape(coefs.shape[1:]),
        components=components, speed_ref=s_ref,
        speed_mean=float(speeds.mean()), speed_std=float(speeds.std(ddof=1)),
        speed_range=[float(speeds.min()), float(speeds.max())],
        cadence_intercept=float(cb[1]), cadence_slope=float(cb[0]), cadence_std=c_std,
        cadence_range=[float(cadences.min() - c_std), float(cadences.max() + c_std)],
        trial_scores=scores, cadence_residuals=c_res, bandwidth=BANDWIDTH,
        noise_std=noise_std, noise_tau_s=tau,
        segment_lengths=seg, bone_lengths_2d=bl2,
        hip_half_width=float(hip_hw), shoulder_half_width=float(sh_hw), meta=meta)


def load_camera_trials(folder: str | Path) -> list[Motion3D]:
    """Every walking trial of a mocap folder, in the side camera frame.

    Uses :func:`pftrack.mocap.load.find_trials` (``trials.csv`` when present,
    else every motion file found; trials whose listed motion is not a walk are
    skipped), then :func:`pftrack.sideview.to_camera`.
    """
    from ..mocap.load import find_trials  # imported late: the gait model works without it

    folder = Path(folder)
    trials = find_trials(folder)
    out = []
    for tr in trials:
        motion = getattr(tr, "motion", "walk") or "walk"
        if "walk" not in str(motion).lower():
            continue
        out.append(to_camera(tr.load()))
    if not out:
        raise PftrackError(f"{folder}: no walking trials found")
    return out


def fit_from_folder(folder: str | Path, n_harmonics: int | None = None,
                    n_components: int = DEFAULT_COMPONENTS) -> GaitModel:
    """Fit the gait model to the walking trials of a mocap folder.

    Parameters
    ----------
    folder : str or Path
        A folder the mocap loader understands (e.g. the CMU set with its
        ``trials.csv``).
    n_harmonics, n_components
        As for :func:`fit_gait_model`.

    Returns
    -------
    GaitModel
        Save it with :meth:`GaitModel.save`.
    """
    model = fit_gait_model(load_camera_trials(folder), n_harmonics=n_harmonics,
                           n_components=n_components)
    model.meta["source"] = f"fit_from_folder({Path(folder).name})"
    return model


def walk_statistics(motion_cam: Motion3D) -> dict[str, float]:
    """Gait statistics of a camera-frame walk, for checking samples against trials.

    Returns
    -------
    dict
        ``cadence`` (cycles/s), ``speed`` (m/s), ``knee_peak`` (98th
        percentile of thigh - shin over both legs, deg: peak swing flexion),
        ``thigh_range`` (2nd to 98th percentile of the left thigh angle, deg),
        ``thigh_corr`` (correlation of left and right thigh angles; -1 is
        anti-phase), ``foot_alternations_per_cycle`` (upward crossings, with
        hysteresis, of left minus right ankle height per gait cycle: 1 when
        the feet take turns being the lower, supporting one).
    """
    tc = trial_channels(motion_cam)
    a = tc.values
    lt, rt = a[:, BONE_INDEX["l_thigh"]], a[:, BONE_INDEX["r_thigh"]]
    knee = wrap_deg(np.concatenate([lt - a[:, BONE_INDEX["l_shin"]],
                                    rt - a[:, BONE_INDEX["r_shin"]]]))
    la, ra = motion_cam.joint("l_ankle")[:, 1], motion_cam.joint("r_ankle")[:, 1]
    n_cycles = motion_cam.n_frames / motion_cam.fps * tc.cycles.cadence
    return {
        "cadence": tc.cycles.cadence,
        "speed": tc.speed,
        "knee_peak": float(np.percentile(knee, 98)),
        "thigh_range": float(np.percentile(lt, 98) - np.percentile(lt, 2)),
        "thigh_corr": float(np.corrcoef(lt, rt)[0, 1]),
        "foot_alternations_per_cycle": float(len(upward_crossings(la - ra, motion_cam.fps))
                                             / n_cycles),
    }


def plausibility_table(model: GaitModel, motions_cam: list[Motion3D], n_samples: int = 30,
                       n_frames: int = 150, fps: float = 30.0, seed: int = 2024) -> str:
    """Text table of :func:`walk_statistics` for real trials and model samples."""
    rng = np.random.default_rng(seed)
    real = [walk_statistics(m) for m in motions_cam]
    samp = [walk_statistics(sample_walk(model, n_frames, fps, rng)) for _ in range(n_samples)]
    lines = [f"{'statistic':24s} {'trials mean [min, max]':>28s} "
             f"{'samples mean [min, max]':>28s}"]
    for k in real[0]:
        r = np.array([x[k] for x in real])
        q = np.array([x[k] for x in samp])
        lines.append(f"{k:24s} {r.mean():8.3f} [{r.min():7.3f}, {r.max():7.3f}] "
                     f"{q.mean():8.3f} [{q.min():7.3f}, {q.max():7.3f}]")
    lines.append(f"({len(real)} trials; {n_samples} samples of {n_frames} frames at {fps:g} fps, "
                 f"seed {seed})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m pftrack.gait.fit MOCAP_DIR [OUT.json]``: fit, report, save."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m pftrack.gait.fit",
                                 description="Fit the gait model to a mocap folder and print "
                                             "its plausibility against the trials.")
    ap.add_argument("mocap", help="mocap folder (e.g. ../shared/data/cmu)")
    ap.add_argument("out", nargs="?", help="write the model JSON here")
    args = ap.parse_args(argv)
    try:
        motions = load_camera_trials(args.mocap)
        model = fit_gait_model(motions)
        model.meta["source"] = f"fit_from_folder({Path(args.mocap).name})"
    except PftrackError as e:
        print(f"error: {e}")
        return 1
    print(f"K = {model.n_harmonics}, held-out RMS (deg) by K: {model.meta['held_out_rms_deg']}")
    print(f"PC variance explained: {model.meta['variance_explained']}")
    print(f"cadence = {model.cadence_intercept:.3f} + {model.cadence_slope:.3f} * speed "
          f"(+- {model.cadence_std:.3f}) cycles/s; speed {model.speed_mean:.3f} +- "
          f"{model.speed_std:.3f} m/s")
    print(plausibility_table(model, motions))
    if args.out:
        model.save(args.out)
        print(f"wrote {args.out} ({len(model.to_json())} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
