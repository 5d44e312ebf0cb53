"""Figures of an experiment (``results.json``): the paper's Fig. 6 A-D counterparts and more.

Every figure is a PNG (matplotlib, Agg backend) with a title, labelled axes and
a legend, so it can be read without the text:

- ``fig6ab_angles.png``: true and estimated joint angles over time for one sequence;
- ``fig6c_pca.png``: true and estimated motion on the first three principal
  components of the true motion (3D axes);
- ``fig6d_conditions.png``: mean joint angle error vs frame for LD/GD x DM/CM,
  one panel per search method;
- ``box_methods.png``: per-sequence joint angle errors of each condition, as labelled and
  with the better left/right labelling;
- ``speed_accuracy.png``: joint angle error vs seconds per frame for both
  methods at several particle / evaluation budgets.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fileio import atomic_path
from ..pose import BONES

COND_COLORS = {"LD+DM": "tab:red", "LD+CM": "tab:orange", "GD+DM": "tab:blue", "GD+CM": "tab:cyan"}
METHOD_COLORS = {"apf": "tab:red", "optimizer": "tab:blue"}
METHOD_LABELS = {"apf": "annealed particle search (apf)", "optimizer": "Powell optimizer (paper)"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    _plt().close(fig)


def _arr(x) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in x], float) \
        if x and isinstance(x[0], list) else np.array([np.nan if v is None else v for v in x], float)


def pick_sequence(results: dict) -> int:
    """The sequence shown in Fig. 6A-C: the longest, ties to the median LD+DM/apf error."""
    seqs = results["sequences"]
    n = np.array([s["frames"] for s in seqs])
    cand = np.flatnonzero(n == n.max())
    err = np.array([seqs[i]["results"]["LD+DM/apf"]["jae_deg"] for i in cand])
    return int(cand[np.argsort(err)[len(err) // 2]])


def fig_angles(results: dict, path: Path, index: int | None = None) -> Path:
    plt = _plt()
    i = pick_sequence(results) if index is None else index
    s = results["sequences"][i]
    fps = results["config"]["fps"]
    truth = _arr(s["truth_joint_angles"])
    t = np.arange(len(truth)) / fps
    fig, axes = plt.subplots(5, 2, figsize=(11, 10), sharex=True)
    for j, ax in enumerate(axes.T.ravel()):
        ax.plot(t, truth[:, j], color="k", lw=2.0, label="truth")
        for m in ("apf", "optimizer"):
            est = _arr(s["results"][f"LD+DM/{m}"]["joint_angles"])
            ax.plot(t, est[:, j], color=METHOD_COLORS[m], lw=1.1, label=f"LD+DM, {METHOD_LABELS[m]}")
        ax.set_title(BONES[j], fontsize=9)
        ax.set_ylabel("angle (deg)", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Fig. 6A/B counterpart: true vs estimated joint angles, sequence {s['name']} "
                 f"({s['frames']} frames at {fps:g} fps)")
    _save(fig, path)
    return path


def fig_pca(results: dict, path: Path, index: int | None = None) -> Path:
    plt = _plt()
    i = pick_sequence(results) if index is None else index
    s = results["sequences"][i]
    truth = _arr(s["truth_joint_angles"])
    mu = truth.mean(0)
    _, _, vt = np.linalg.svd(truth - mu, full_matrices=False)
    basis = vt[:3].T
    fig = plt.figure(figsize=(12, 5.5))
    for k, m in enumerate(("apf", "optimizer")):
        est = _arr(s["results"][f"LD+DM/{m}"]["joint_angles"])
        ok = np.isfinite(est).all(1)
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        pt, pe = (truth - mu) @ basis, (est[ok] - mu) @ basis
        ax.plot(*pt.T, color="tab:blue", lw=2, label="ground truth")
        ax.plot(*pe.T, color="tab:red", lw=1.2, label=f"estimate (LD+DM, {m})")
        ax.scatter(*pt[0], color="k", s=20, label="first frame")
        ax.set_xlabel("PC 1 (deg)"); ax.set_ylabel("PC 2 (deg)"); ax.set_zlabel("PC 3 (deg)")
        ax.set_title(METHOD_LABELS[m], fontsize=10)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Fig. 6C counterpart: true and estimated joint angles on the first three principal "
                 f"components of the true motion, {s['name']}")
    _save(fig, path)
    return path


def fig_conditions(results: dict, path: Path) -> Path:
    plt = _plt()
    fps = results["config"]["fps"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, m in zip(axes, ("apf", "optimizer")):
        for cond, color in COND_COLORS.items():
            curves = [_arr(s["results"][f"{cond}/{m}"]["per_frame_joint_error"]) for s in results["sequences"]]
            n = max(len(c) for c in curves)
            M = np.full((len(curves), n), np.nan)
            for r, c in enumerate(curves):
                M[r, :len(c)] = c
            cnt = np.isfinite(M).sum(0)
            mean = np.where(cnt > 0, np.nansum(M, 0) / np.maximum(cnt, 1), np.nan)
            ax.plot(np.arange(n), mean, color=color, lw=1.6, label=f"{cond} (mean of {len(curves)} sequences)")
            if len(curves) > 1:
                ax.fill_between(np.arange(n), np.nanpercentile(M, 25, axis=0), np.nanpercentile(M, 75, axis=0),
                                color=color, alpha=0.12)
        ax.axhline(15, color="gray", ls=":", lw=1, label="failure threshold 15 deg")
        ax.set_title(METHOD_LABELS[m])
        ax.set_xlabel(f"frame ({fps:g} fps)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("joint angle error (deg), band = inter-quartile range")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 6D counterpart: error vs frame, local (LD) vs global (GD) dynamics, "
                 "deformable (DM) vs cardboard (CM) body model")
    _save(fig, path)
    return path


def fig_box(results: dict, path: Path) -> Path:
    plt = _plt()
    names = [c["name"] for c in results["conditions"]]
    data = [[s["results"][c]["jae_deg"] for s in results["sequences"]] for c in names]
    fig, ax = plt.subplots(figsize=(11, 4.8))
    bp = ax.boxplot(data, patch_artist=True, showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), names, rotation=20, fontsize=9)
    for patch, name in zip(bp["boxes"], names):
        patch.set_facecolor(METHOD_COLORS[name.split("/")[1]]); patch.set_alpha(0.35)
    from .protocol import per_sequence

    for k, (d, name) in enumerate(zip(data, names)):
        x = np.full(len(d), k + 1) + np.linspace(-0.12, 0.12, len(d))
        ax.scatter(x, d, s=10, color="k", zorder=3)
        # The same sequences with their better left/right labelling (DESIGN.md): a cross below a dot
        # is error that a relabelling of the whole track removes.
        ax.scatter(x, per_sequence(results, name, "jae_relabelled_deg"), s=14, marker="x", color="tab:green",
                   lw=0.9, zorder=4)
    ax.set_yscale("log")
    from matplotlib.ticker import FormatStrFormatter
    ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.yaxis.set_minor_formatter(FormatStrFormatter("%g"))
    ax.set_ylabel("per-sequence joint angle error (deg, log scale)")
    ax.grid(alpha=0.3, axis="y")
    from matplotlib.patches import Patch
    ax.legend(handles=[Patch(color=METHOD_COLORS[m], alpha=0.35, label=METHOD_LABELS[m]) for m in METHOD_COLORS]
              + [ax.scatter([], [], s=10, color="k", label="one sequence, as labelled"),
                 ax.scatter([], [], s=14, marker="x", color="tab:green", lw=0.9,
                            label="the same, better left/right labelling")], fontsize=8)
    ax.set_title(f"Per-sequence joint angle error by condition (n = {len(results['sequences'])} sequences; "
                 "box = quartiles, triangle = mean)")
    _save(fig, path)
    return path


def fig_speed(results: dict, path: Path) -> Path:
    plt = _plt()
    pts = results.get("speed_accuracy") or []
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for m in ("apf", "optimizer"):
        rows = sorted((p for p in pts if p["method"] == m), key=lambda p: p["s_per_frame"])
        if not rows:
            continue
        x = [p["s_per_frame"] for p in rows]
        y = [p["jae_deg"] for p in rows]
        ax.plot(x, y, "o-", color=METHOD_COLORS[m], label=METHOD_LABELS[m])
        for p in rows:
            ax.annotate(p["label"], (p["s_per_frame"], p["jae_deg"]), fontsize=8,
                        textcoords="offset points", xytext=(4, 4))
    ax.set_xscale("log")
    ax.set_xlabel("seconds per frame (log scale)")
    ax.set_ylabel("mean joint angle error (deg)")
    n = pts[0]["n"] if pts else 0
    ax.set_title(f"Speed vs accuracy (LD+DM, mean of {n} sequence(s));\n"
                 "labels: particles x layers, or optimizer evaluations per frame", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    _save(fig, path)
    return path


def write_figures(results: dict, out_dir: str | Path) -> list[Path]:
    """Write every figure into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    present = {c["name"] for c in results["conditions"]}
    paths = []
    if {"LD+DM/apf", "LD+DM/optimizer"} <= present:
        paths += [fig_angles(results, out / "fig6ab_angles.png"), fig_pca(results, out / "fig6c_pca.png")]
    if all(f"{c}/{m}" in present for c in COND_COLORS for m in METHOD_COLORS):
        paths.append(fig_conditions(results, out / "fig6d_conditions.png"))
    paths.append(fig_box(results, out / "box_methods.png"))
    if results.get("speed_accuracy"):
        paths.append(fig_speed(results, out / "speed_accuracy.png"))
    return paths
