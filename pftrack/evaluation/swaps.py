"""How much of each track's error is a left/right limb exchange, from an experiment's ``results.json``.

``python -m pftrack.evaluation.swaps OUT/results.json [--bones]``

A binary side-view silhouette looks the same with the subject's left and right
limbs exchanged, so a track can follow the right motion with the wrong labels.
For every condition this reports the mean over sequences of the three figures of
DESIGN.md "Left/right labels" (:func:`pftrack.evaluation.metrics.label_errors`):
the joint angle error as labelled, with the better of the two whole-track
labellings, and the fraction of frames exchanged (the exchanged truth closer by
more than ``EXCHANGE_MARGIN_DEG``), with the sequences where more than 10 % of
the frames are exchanged. Files written before these figures existed get them
from their stored angles. ``--bones`` adds the mean error of each joint angle per
condition (frames 0-1 excluded), which tells the legs' error from the arms'.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import PftrackError


def swap_table(results: dict) -> dict:
    """Condition -> ``n``, ``jae_deg``, ``jae_relabelled_deg``, ``frames_exchanged`` (means over
    sequences) and ``sequences_exchanged`` (sequences with more than 10 % of frames exchanged).

    Parameters
    ----------
    results : dict
        The content of ``results.json``; only ``sequences`` (and ``conditions`` if present) are read.
    """
    from .protocol import add_label_figures, label_summary

    add_label_figures(results)
    names = dict.fromkeys(n for s in results["sequences"] for n in s["results"])
    out = {}
    for name in names:
        rows = [s["results"][name] for s in results["sequences"] if name in s["results"]]
        d = label_summary(rows)
        out[name] = {"n": len(rows), "jae_deg": d["jae_deg_mean"], "jae_relabelled_deg": d["jae_relabelled_deg_mean"],
                     "frames_exchanged": d["frames_exchanged_mean"], "sequences_exchanged": d["sequences_exchanged"]}
    return out


def bone_table(results: dict) -> dict:
    """Condition -> mean over sequences of each joint angle's mean absolute error (degrees), by bone name."""
    from ..angles import wrap_deg
    from ..pose import BONES, N_JOINT_ANGLES

    out: dict = {}
    for s in results["sequences"]:
        truth = np.array(s["truth_joint_angles"], float)[2:]
        for name, r in s["results"].items():
            est = np.array(r["joint_angles"], float)[2:]
            out.setdefault(name, []).append(np.nanmean(np.abs(wrap_deg(est - truth)), axis=0))
    return {name: dict(zip(BONES[:N_JOINT_ANGLES], map(float, np.mean(rows, axis=0))))
            for name, rows in out.items()}


def main(argv=None) -> int:
    """Print the table of :func:`swap_table` for a results.json."""
    from .protocol import load_results

    ap = argparse.ArgumentParser(prog="python -m pftrack.evaluation.swaps", description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json of `pftrack experiment`")
    ap.add_argument("--bones", action="store_true", help="also the mean error of each joint angle")
    a = ap.parse_args(argv)
    try:
        results = load_results(a.results)
    except PftrackError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    table = swap_table(results)
    print("| condition | n | JAE as labelled (°) | JAE, better left/right labelling (°) | frames exchanged "
          "| sequences with > 10 % exchanged |")
    print("|---|---|---|---|---|---|")
    for name, d in table.items():
        print(f"| {name} | {d['n']} | {d['jae_deg']:.2f} | {d['jae_relabelled_deg']:.2f} | "
              f"{100 * d['frames_exchanged']:.0f} % | {d['sequences_exchanged']} |")
    if a.bones:
        bones = bone_table(results)
        names = list(next(iter(bones.values())))
        print("\n| condition | " + " | ".join(names) + " |")
        print("|---|" + "---|" * len(names))
        for cond, d in bones.items():
            print(f"| {cond} | " + " | ".join(f"{d[b]:.1f}" for b in names) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
