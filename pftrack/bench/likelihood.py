"""Benchmark of the silhouette likelihood E_lik (Eq. 13).

On the same observed silhouette and the same particles it measures particles
scored per second by (a) the numba kernel on all threads (2 here), (b) the same
kernel on one thread, and (c) a straightforward per-particle Python loop with
``cv2.fillPoly``, ``cv2.distanceTransform(DIST_L2, DIST_MASK_PRECISE)`` and NumPy.
Each rate is the median of ``repeats`` timed runs, the three interleaved so
that the load of other processes on the machine hits them alike.

The particles are synthetic people: five limb-like closed contours (torso with
head, two legs, two arms) from the 2D pose model's forward kinematics at
random walking-like angles, in a region of the default canonical size.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from ..environment import cpu_model, jit_target
from ..pose import BONE_INDEX, JOINT_INDEX, N_BONES, forward_kinematics

#: Bone lengths (region pixels) of a person 100 px tall, feet to head top.
_LENGTHS = {"torso": 30.0, "head": 17.0, "l_thigh": 25.0, "l_shin": 24.0, "r_thigh": 25.0,
            "r_shin": 24.0, "l_upper_arm": 17.0, "l_forearm": 16.0, "r_upper_arm": 17.0,
            "r_forearm": 16.0, "v_l_hip": 2.0, "v_r_hip": 2.0, "v_l_shoulder": 27.0,
            "v_r_shoulder": 27.0}
#: Each part: three joints of a chain and the half widths at them.
_PARTS = (
    (("root", "neck", "head_top"), (9.0, 6.0, 6.0)),
    (("l_hip", "l_knee", "l_ankle"), (6.0, 4.5, 3.0)),
    (("r_hip", "r_knee", "r_ankle"), (6.0, 4.5, 3.0)),
    (("l_shoulder", "l_elbow", "l_wrist"), (3.5, 3.0, 2.5)),
    (("r_shoulder", "r_elbow", "r_wrist"), (3.5, 3.0, 2.5)),
)


def chain_contour(pts, half_widths, k: int = 48) -> np.ndarray:
    """Closed contour (..., k, 2) around a 3-joint chain (..., 3, 2) with rounded ends.

    The offset direction turns smoothly through the middle joint, so a bent
    limb gives a non-convex but (for moderate bends) simple polygon.
    """
    pts = np.asarray(pts, float)
    hw = np.asarray(half_widths, float)
    n_cap = k // 4
    n_side = (k - 2 * n_cap) // 2
    n_cap = (k - 2 * n_side) // 2
    extra = k - 2 * n_side - 2 * n_cap  # 0 or 1, put in the end cap
    d1 = pts[..., 1, :] - pts[..., 0, :]
    d2 = pts[..., 2, :] - pts[..., 1, :]
    d1 = d1 / np.maximum(np.linalg.norm(d1, axis=-1, keepdims=True), 1e-9)
    d2 = d2 / np.maximum(np.linalg.norm(d2, axis=-1, keepdims=True), 1e-9)
    u = np.linspace(0.0, 2.0, n_side)
    b = np.clip((u - 0.7) / 0.6, 0.0, 1.0)
    b = b * b * (3 - 2 * b)
    seg = np.minimum(u, 1.9999).astype(int)
    frac = u - seg
    p = np.where((seg == 0)[:, None], pts[..., [0], :] + frac[:, None] * (pts[..., [1], :] - pts[..., [0], :]),
                 pts[..., [1], :] + frac[:, None] * (pts[..., [2], :] - pts[..., [1], :]))
    w = np.interp(u, [0.0, 1.0, 2.0], hw)
    d = (1 - b)[:, None] * d1[..., None, :] + b[:, None] * d2[..., None, :]
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    nrm = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    right = p + w[:, None] * nrm
    left = p - w[:, None] * nrm

    def cap(centre, direction, r, n):
        # Half circle from +normal round the far side to -normal.
        a = np.linspace(0.0, np.pi, n + 2)[1:-1]
        nn = np.stack([-direction[..., 1], direction[..., 0]], axis=-1)
        return (centre[..., None, :] + r * (np.cos(a)[:, None] * nn[..., None, :]
                                            + np.sin(a)[:, None] * direction[..., None, :]))

    end = cap(pts[..., 2, :], d2, hw[2], n_cap + extra)
    start = cap(pts[..., 0, :], -d1, hw[0], n_cap)
    return np.concatenate([right, end, left[..., ::-1, :], start], axis=-2)


def person_polys(angles_deg, root, k: int = 48) -> np.ndarray:
    """Five part contours (..., 5, k, 2) of synthetic people posed by (..., 14) angles."""
    lengths = np.array([_LENGTHS[n] for n in sorted(_LENGTHS, key=BONE_INDEX.get)])
    joints = forward_kinematics(angles_deg, root, lengths)
    parts = [chain_contour(joints[..., [JOINT_INDEX[j] for j in names], :], hw, k)
             for names, hw in _PARTS]
    return np.stack(parts, axis=-3)


def walking_particles(rng: np.random.Generator, n: int, shape=(120, 70), k: int = 48,
                      spread: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A reference pose's polygons (5, k, 2) and n perturbed particles (n, 5, k, 2).

    The reference stands in the middle of a region of ``shape``, feet on the
    row ``0.9 H``; particles perturb every angle by up to ``spread`` times a
    walking range and the root by a few pixels.
    """
    h, w = shape
    base = np.zeros(N_BONES)
    for name, a in (("l_thigh", 20.0), ("l_shin", 5.0), ("r_thigh", -15.0), ("r_shin", -35.0),
                    ("l_upper_arm", -15.0), ("l_forearm", 5.0), ("r_upper_arm", 15.0),
                    ("r_forearm", 35.0), ("torso", 3.0), ("head", 3.0), ("v_l_shoulder", 3.0),
                    ("v_r_shoulder", 3.0)):
        base[BONE_INDEX[name]] = a
    root0 = np.array([w / 2.0, 0.9 * h - 50.0])
    amp = np.full(N_BONES, 25.0)
    amp[[BONE_INDEX[b] for b in ("torso", "head", "v_l_shoulder", "v_r_shoulder")]] = 6.0
    amp[[BONE_INDEX[b] for b in ("v_l_hip", "v_r_hip")]] = 30.0
    angles = base + spread * amp * rng.uniform(-1, 1, (n, N_BONES))
    root = root0 + spread * rng.uniform(-5, 5, (n, 2))
    return person_polys(base, root0, k), person_polys(angles, root, k)


def _opencv_loop(observed_dt32: np.ndarray, polys: np.ndarray) -> np.ndarray:
    """Baseline (c): what one would write first, one particle at a time."""
    import cv2

    h, w = observed_dt32.shape
    out = np.empty(len(polys))
    for i, pose in enumerate(polys):
        mask = np.zeros((h, w), np.uint8)
        for poly in pose:
            cv2.fillPoly(mask, [np.round(poly * 256).astype(np.int32)], 1, cv2.LINE_8, 8)
        if not mask.any():
            out[i] = np.inf
            continue
        dt = cv2.distanceTransform((mask == 0).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        out[i] = np.mean((dt - observed_dt32) ** 2)
    return out


def run_likelihood_benchmark(particles: int = 2000, repeats: int = 5, seed: int = 0,
                             verbose: bool = True) -> dict:
    """Time the likelihood three ways on the same inputs; return (and print) the rates.

    Parameters
    ----------
    particles : int
        Particles scored per timed run.
    repeats : int
        Timed runs per variant; rates are medians.
    seed : int
        Seed of the particle generator.
    verbose : bool
        Print the report.

    Returns
    -------
    dict
        ``region`` (H, W), ``particles``, ``threads``, rates ``numba_parallel``,
        ``numba_1thread``, ``opencv_loop`` (particles/s), the ratios
        ``parallel_over_opencv`` and ``parallel_over_1thread``, the best run of
        each (``best``), every run's rate (``runs``), the calling thread's CPU
        time per particle of (b) and (c) (``cpu_us_per_particle``, timed in
        extra interleaved runs) and its ratio ``cpu_opencv_over_1thread``
        (robust to other processes' load, which wall-clock rates are not), and
        the machine.
    """
    import cv2
    import numba

    from ..likelihood import SilhouetteLikelihood, rasterize
    from ..likelihood.roi import DEFAULT_HEIGHT, DEFAULT_MARGIN

    rng = np.random.default_rng(seed)
    pad = int(round(DEFAULT_MARGIN * DEFAULT_HEIGHT))
    shape = (DEFAULT_HEIGHT + 2 * pad, 50 + 2 * pad)
    ref, polys = walking_particles(rng, particles, shape)
    lik = SilhouetteLikelihood(rasterize(ref, shape))
    ci32 = lik.observed_dt.astype(np.float32)
    n_threads = numba.config.NUMBA_NUM_THREADS
    lik.score(polys[:10])  # compile / load the cache outside the timings

    def timed(fn):
        t0 = time.perf_counter()
        fn()
        return particles / (time.perf_counter() - t0)

    def cpu_timed(fn):
        # CPU time of the calling thread: (b) and (c) run on it alone, and unlike
        # wall time it does not count the waits of a machine loaded by others.
        t0 = time.thread_time()
        fn()
        return (time.thread_time() - t0) / particles * 1e6

    def numba_threads(n):
        def run():
            numba.set_num_threads(n)
            try:
                lik.score(polys)
            finally:
                numba.set_num_threads(n_threads)
        return run

    runs = {"numba_parallel": [], "numba_1thread": [], "opencv_loop": []}
    cpu = {"numba_1thread": [], "opencv_loop": []}
    for _ in range(repeats):
        runs["numba_parallel"].append(timed(numba_threads(n_threads)))
        runs["numba_1thread"].append(timed(numba_threads(1)))
        runs["opencv_loop"].append(timed(lambda: _opencv_loop(ci32, polys)))
        cpu["numba_1thread"].append(cpu_timed(numba_threads(1)))
        cpu["opencv_loop"].append(cpu_timed(lambda: _opencv_loop(ci32, polys)))
    rates = {k: statistics.median(v) for k, v in runs.items()}
    cpu_us = {k: statistics.median(v) for k, v in cpu.items()}
    e_numba = lik.score(polys)
    e_cv = _opencv_loop(ci32, polys)
    ok = np.isfinite(e_cv) & (e_numba < lik.invalid_energy)
    result = {
        "region": list(shape),
        "pixels": shape[0] * shape[1],
        "particles": particles,
        "repeats": repeats,
        "threads": n_threads,
        **rates,
        "parallel_over_opencv": rates["numba_parallel"] / rates["opencv_loop"],
        "parallel_over_1thread": rates["numba_parallel"] / rates["numba_1thread"],
        "best": {k: max(v) for k, v in runs.items()},
        "cpu_us_per_particle": cpu_us,
        "cpu_opencv_over_1thread": cpu_us["opencv_loop"] / cpu_us["numba_1thread"],
        "runs": runs,
        "median_rel_energy_diff_vs_opencv": float(np.median(np.abs(e_numba[ok] - e_cv[ok])
                                                            / np.maximum(e_cv[ok], 1e-12))),
        "machine": {"nproc": os.cpu_count(), "cpu": cpu_model() or "unknown", "jit_target": jit_target(),
                    "numba": numba.__version__,
                    "threading_layer": numba.threading_layer(), "opencv": cv2.__version__,
                    "opencv_threads": cv2.getNumThreads()},
    }
    if verbose:
        print(f"likelihood benchmark: region {shape[0]} x {shape[1]} px, {particles} particles, "
              f"median of {repeats}")
        print(f"  machine: {result['machine']['nproc']} CPUs ({result['machine']['cpu']}), "
              f"numba {numba.__version__} ({result['machine']['threading_layer']})")
        print(f"  (a) numba kernel, {n_threads} threads : {rates['numba_parallel']:10.0f} particles/s")
        print(f"  (b) numba kernel, 1 thread  : {rates['numba_1thread']:10.0f} particles/s")
        print(f"  (c) OpenCV + NumPy loop     : {rates['opencv_loop']:10.0f} particles/s")
        print(f"  a/c = {result['parallel_over_opencv']:.1f}   a/b = {result['parallel_over_1thread']:.2f}"
              f"   (issue 13's targets: a >= 40000/s, a/c >= 7, a/b >= 1.8)")
        best = result["best"]
        print(f"  best runs: a {best['numba_parallel']:.0f}, b {best['numba_1thread']:.0f}, "
              f"c {best['opencv_loop']:.0f} particles/s")
        print(f"  CPU time of the calling thread, median of {repeats}: (b) {cpu_us['numba_1thread']:.1f} us, "
              f"(c) {cpu_us['opencv_loop']:.1f} us per particle, c/b = {result['cpu_opencv_over_1thread']:.2f}")
        print(f"  energies (a) vs (c): median relative difference "
              f"{result['median_rel_energy_diff_vs_opencv']:.3f} (boundary-pixel coverage rules differ)")
    return result


def _rank_agreement(fine: np.ndarray, coarse: np.ndarray) -> tuple[float, float]:
    """Spearman's rho of two energy vectors and the fraction of fine's best 10 % inside coarse's best 20 %."""
    from scipy import stats

    n = len(fine)
    top_f = np.argsort(fine, kind="stable")[:max(1, n // 10)]
    top_c = np.argsort(coarse, kind="stable")[:max(1, n // 5)]
    return float(stats.spearmanr(fine, coarse)[0]), float(np.isin(top_f, top_c).mean())


def run_coarse_benchmark(frames: int = 12, particles: int = 600, repeats: int = 5, seed: int = 0,
                         spreads=(2.0, 5.0, 10.0), verbose: bool = True) -> dict:
    """How well level 1 (half resolution) ranks particle clouds against level 0, and how much faster it is.

    A held-out gait-model walk (``frames`` frames at 30 fps, the held-out body
    shape, 200 px tall) is rendered with its true states and its body model
    (built from frame 0, as the tracker's). Around every true state, clouds of
    ``particles`` states: every angle perturbed by N(0, s) degrees and the root
    by N(0, s / 2.5) px, for each s in ``spreads`` (from the last annealing
    layers, 2 deg, to the first, 10 deg). Each cloud is scored at both levels by
    ``PoseScorer`` and compared: Spearman's rho and the fraction of level 0's
    best 10 % of particles that are in level 1's best 20 %. Speed: the two
    levels timed interleaved on the same clouds (all threads), as particles per
    second through ``PoseScorer.score`` (posing included) and through the kernel
    alone (``SilhouetteLikelihood.score`` on posed polygons).

    Returns
    -------
    dict
        ``per_spread``: spread -> medians (over frames) of ``spearman``,
        ``top10_in_top20``, ``energy_ratio`` (level 1 / level 0, median per
        cloud), their minima ``spearman_min``, ``top10_in_top20_min``; ``speed``:
        rates ``fine``, ``coarse`` (PoseScorer) and ``fine_kernel``,
        ``coarse_kernel``, with the ratios ``coarse_over_fine`` and
        ``coarse_over_fine_kernel``; the settings.
    """
    from ..body.score import PoseScorer
    from ..evaluation.sequences import render_validation_sequence
    from ..gait.model import load_default_gait_model
    from ..gait.sample import sample_walk
    from ..render.shapes import holdout_shape

    fps = 30.0
    walk = sample_walk(load_default_gait_model(), frames, fps, np.random.default_rng([seed, 7]))
    seq = render_validation_sequence(walk, holdout_shape(), fps, height_px=200)
    body = seq.bodies["deformable"]
    rng = np.random.default_rng(seed)
    per = {s: {"spearman": [], "top10_in_top20": [], "energy_ratio": []} for s in spreads}
    scorers, clouds = [], []
    for t in range(frames):
        sc = PoseScorer(seq.masks[t], body)
        for s in spreads:
            noise = rng.normal(0.0, 1.0, (particles, 16)) * np.r_[np.full(14, s), s / 2.5, s / 2.5]
            st = seq.truth[t] + noise
            fine, coarse = sc.score(st), sc.score(st, level=1)
            rho, keep = _rank_agreement(fine, coarse)
            per[s]["spearman"].append(rho)
            per[s]["top10_in_top20"].append(keep)
            per[s]["energy_ratio"].append(float(np.median(coarse / fine)))
            scorers.append(sc)
            clouds.append(st)
    polys = [sc.polygons_roi(st) for sc, st in zip(scorers, clouds)]
    n_total = sum(len(c) for c in clouds)

    def timed(fn):
        t0 = time.perf_counter()
        fn()
        return n_total / (time.perf_counter() - t0)

    runs = {"fine": [], "coarse": [], "fine_kernel": [], "coarse_kernel": []}
    for _ in range(repeats):
        for level, key in ((0, "fine"), (1, "coarse")):
            runs[key].append(timed(lambda: [sc.score(st, level) for sc, st in zip(scorers, clouds)]))
            runs[key + "_kernel"].append(timed(lambda: [sc.likelihood.score(p, level)
                                                        for sc, p in zip(scorers, polys)]))
    rates = {k: statistics.median(v) for k, v in runs.items()}
    result = {
        "frames": frames, "particles": particles, "repeats": repeats, "spreads_deg": list(spreads),
        "region": list(scorers[0].likelihood.shape), "coarse_region": list(scorers[0].likelihood.coarse.shape),
        "per_spread": {str(s): {**{k: float(np.median(v)) for k, v in d.items()},
                                "spearman_min": float(np.min(d["spearman"])),
                                "top10_in_top20_min": float(np.min(d["top10_in_top20"]))}
                       for s, d in per.items()},
        "speed": {**rates, "coarse_over_fine": rates["coarse"] / rates["fine"],
                  "coarse_over_fine_kernel": rates["coarse_kernel"] / rates["fine_kernel"], "runs": runs},
    }
    if verbose:
        print(f"coarse likelihood level: {frames} frames of a held-out gait-model walk, region "
              f"{result['region'][0]} x {result['region'][1]} -> {result['coarse_region'][0]} x "
              f"{result['coarse_region'][1]}, {particles} particles per cloud")
        print("  spread (deg)  Spearman median (min)  top-10% kept in top-20% median (min)  E1/E0")
        for s in spreads:
            d = result["per_spread"][str(s)]
            print(f"  {s:12.1f}  {d['spearman']:8.3f} ({d['spearman_min']:.3f})        "
                  f"{d['top10_in_top20']:8.3f} ({d['top10_in_top20_min']:.3f})               "
                  f"{d['energy_ratio']:.3f}")
        sp = result["speed"]
        print(f"  speed, median of {repeats} interleaved: PoseScorer level 0 {sp['fine']:.0f}/s, level 1 "
              f"{sp['coarse']:.0f}/s (x{sp['coarse_over_fine']:.2f}); kernel alone level 0 "
              f"{sp['fine_kernel']:.0f}/s, level 1 {sp['coarse_kernel']:.0f}/s (x{sp['coarse_over_fine_kernel']:.2f})")
    return result


def run_setup_benchmark(frames: int = 30, frame_shape=(480, 640), particles: int = 300, seed: int = 0,
                        verbose: bool = True) -> dict:
    """Per-frame scorer set-up (region, resampling, observed DT) as a tracker does it, new path against the old one.

    A held-out gait-model walk (200 px tall, 30 fps) is pasted into frames of
    ``frame_shape``. Per frame, in turn: (new) ``PoseScorer(mask, body)``, i.e.
    ``roi_coverage`` (numba bounding box and sparse area resampling) and
    ``SilhouetteLikelihood``; (old) the same region by the dense overlap
    matrices in NumPy (``reference_area_cover``, BLAS matrix products, the
    former ``make_roi``) and ``SilhouetteLikelihood``; then ``particles``
    states scored on all threads, as the tracker's search does between two
    set-ups (this is what made BLAS's threads and numba's compete). The region
    masks of both paths are checked equal.

    Returns
    -------
    dict
        Median and mean milliseconds per frame of ``new`` and ``old``, their ratio, and the settings.
    """
    from ..body.score import PoseScorer
    from ..evaluation.sequences import render_validation_sequence
    from ..gait.model import load_default_gait_model
    from ..gait.sample import sample_walk
    from ..likelihood import SilhouetteLikelihood, cover_to_mask
    from ..likelihood.reference import reference_area_cover
    from ..likelihood.roi import DEFAULT_HEIGHT, DEFAULT_MARGIN, roi_coverage
    from ..render.shapes import holdout_shape

    walk = sample_walk(load_default_gait_model(), frames, 30.0, np.random.default_rng([seed, 7]))
    seq = render_validation_sequence(walk, holdout_shape(), 30.0, height_px=200)
    body = seq.bodies["deformable"]
    h, w = seq.masks.shape[1:]
    H, W = max(frame_shape[0], h + 20), max(frame_shape[1], w + 20)
    masks = np.zeros((frames, H, W), np.uint8)
    y0, x0 = (H - h) // 2, (W - w) // 2
    masks[:, y0:y0 + h, x0:x0 + w] = seq.masks > 0
    rng = np.random.default_rng(seed)
    new_ms, old_ms = [], []
    PoseScorer(masks[0], body).score(seq.truth[:2])  # compile / load the kernels outside the timings
    for t in range(frames):
        t0 = time.perf_counter()
        sc = PoseScorer(masks[t], body)
        t1 = time.perf_counter()
        roi, cover = roi_coverage(masks[t])  # (not timed) the region's placement, for the old path's grid
        t2 = time.perf_counter()
        step = 1.0 / roi.scale
        dense = reference_area_cover(masks[t], roi.offset[1] - 0.5 * step, roi.offset[0] - 0.5 * step, step,
                                     roi.shape)
        old = SilhouetteLikelihood(cover_to_mask(dense), roi=roi)
        t3 = time.perf_counter()
        if not np.array_equal(old.observed, sc.likelihood.observed):
            raise AssertionError(f"frame {t}: the dense and the numba region masks differ")
        new_ms.append((t1 - t0) * 1e3)
        old_ms.append((t3 - t2) * 1e3)
        sc.score(seq.truth[t] + rng.normal(0, 3.0, (particles, 16)))
    res = {"frames": frames, "frame_shape": [H, W], "particles_between": particles,
           "new_ms_median": statistics.median(new_ms), "old_ms_median": statistics.median(old_ms),
           "new_ms_mean": float(np.mean(new_ms)), "old_ms_mean": float(np.mean(old_ms)),
           "height": DEFAULT_HEIGHT, "margin": DEFAULT_MARGIN}
    res["old_over_new"] = res["old_ms_median"] / res["new_ms_median"]
    if verbose:
        print(f"scorer set-up per frame ({frames} frames of {H} x {W}, {particles} particles scored between):")
        print(f"  new (numba region + SilhouetteLikelihood): median {res['new_ms_median']:.2f} ms, "
              f"mean {res['new_ms_mean']:.2f} ms")
        print(f"  old (dense BLAS region + SilhouetteLikelihood): median {res['old_ms_median']:.2f} ms, "
              f"mean {res['old_ms_mean']:.2f} ms   old/new = {res['old_over_new']:.1f}")
    return res


def main(argv=None) -> dict:
    """``pftrack bench likelihood [--particles N] [--repeats R] [--coarse | --setup] [--frames F] [--json]``."""
    ap = argparse.ArgumentParser(prog="pftrack bench likelihood", description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=None,
                    help="particles per timed run (default 2000), or per cloud with --coarse (default 600)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--coarse", action="store_true",
                    help="rank agreement and speed of the half-resolution level against the full one "
                         "(run_coarse_benchmark)")
    ap.add_argument("--setup", action="store_true",
                    help="per-frame scorer set-up cost, new path against the former dense one (run_setup_benchmark)")
    ap.add_argument("--frames", type=int, default=None, help="frames of the rendered walk (--coarse 12, --setup 30)")
    ap.add_argument("--json", action="store_true", help="print the result as JSON instead of a report")
    args = ap.parse_args(argv)
    if args.setup:
        res = run_setup_benchmark(args.frames or 30, particles=args.particles or 300, verbose=not args.json)
    elif args.coarse:
        res = run_coarse_benchmark(args.frames or 12, args.particles or 600, args.repeats, verbose=not args.json)
    else:
        res = run_likelihood_benchmark(args.particles or 2000, args.repeats, verbose=not args.json)
    if args.json:
        print(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
