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
import platform
import statistics
import time

import numpy as np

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


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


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
        each (``best``), every run's rate (``runs``), and the machine.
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

    def numba_threads(n):
        def run():
            numba.set_num_threads(n)
            try:
                lik.score(polys)
            finally:
                numba.set_num_threads(n_threads)
        return run

    runs = {"numba_parallel": [], "numba_1thread": [], "opencv_loop": []}
    for _ in range(repeats):
        runs["numba_parallel"].append(timed(numba_threads(n_threads)))
        runs["numba_1thread"].append(timed(numba_threads(1)))
        runs["opencv_loop"].append(timed(lambda: _opencv_loop(ci32, polys)))
    rates = {k: statistics.median(v) for k, v in runs.items()}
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
        "runs": runs,
        "median_rel_energy_diff_vs_opencv": float(np.median(np.abs(e_numba[ok] - e_cv[ok])
                                                            / np.maximum(e_cv[ok], 1e-12))),
        "machine": {"nproc": os.cpu_count(), "cpu": _cpu_model(), "numba": numba.__version__,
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
              f"   (targets: a >= 10000/s, a/c >= 5, a/b >= 1.7)")
        best = result["best"]
        print(f"  best runs: a {best['numba_parallel']:.0f}, b {best['numba_1thread']:.0f}, "
              f"c {best['opencv_loop']:.0f} particles/s")
        print(f"  energies (a) vs (c): median relative difference "
              f"{result['median_rel_energy_diff_vs_opencv']:.3f} (boundary-pixel coverage rules differ)")
    return result


def main(argv=None) -> dict:
    """``pftrack bench likelihood [--particles N] [--repeats R] [--json]``."""
    ap = argparse.ArgumentParser(prog="pftrack bench likelihood", description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true", help="print the result as JSON instead of a report")
    args = ap.parse_args(argv)
    res = run_likelihood_benchmark(args.particles, args.repeats, verbose=not args.json)
    if args.json:
        print(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
