"""How much of each track's error is a left/right limb swap, from an experiment's ``results.json``.

``python -m pftrack.evaluation.swaps OUT/results.json``

A binary side-view silhouette looks the same with the subject's left and right
limbs exchanged, so a track can follow the right motion with the wrong labels.
For every sequence and condition this reports the joint angle error as labelled
and the error up to that swap (per frame, the smaller of the errors against the
truth and against the truth with left and right exchanged), and the fraction of
frames where the swapped truth is closer by more than ``SWAP_MARGIN_DEG``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .metrics import per_frame_joint_error

SWAP_MARGIN_DEG = 5.0


def swap_table(results: dict) -> dict:
    """Condition -> mean JAE as labelled, mean JAE up to a swap, mean fraction of swapped frames, n."""
    from ..track.initialise import swap_left_right

    rows: dict = {}
    for s in results["sequences"]:
        truth = np.array(s["truth_joint_angles"], float)
        swapped = swap_left_right(np.concatenate([truth, np.zeros((len(truth), 4))], axis=1))[:, :10]
        for name, r in s["results"].items():
            est = np.array(r["joint_angles"], float)
            e, e_sw = (per_frame_joint_error(est[2:], t[2:]) for t in (truth, swapped))
            d = rows.setdefault(name, {"labelled": [], "up_to_swap": [], "swapped_frames": []})
            d["labelled"].append(float(np.nanmean(e)))
            d["up_to_swap"].append(float(np.nanmean(np.fmin(e, e_sw))))
            d["swapped_frames"].append(float(np.mean(e_sw < e - SWAP_MARGIN_DEG)))
    return {name: {"n": len(d["labelled"]), "jae_deg": float(np.mean(d["labelled"])),
                   "jae_up_to_swap_deg": float(np.mean(d["up_to_swap"])),
                   "swapped_frames": float(np.mean(d["swapped_frames"])),
                   "sequences_with_swaps": int(sum(f > 0.1 for f in d["swapped_frames"]))}
            for name, d in rows.items()}


def main(argv=None) -> int:
    from .protocol import load_results

    ap = argparse.ArgumentParser(prog="python -m pftrack.evaluation.swaps", description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json of `pftrack experiment`")
    a = ap.parse_args(argv)
    table = swap_table(load_results(a.results))
    print("| condition | n | JAE as labelled (°) | JAE up to a left/right swap (°) | frames swapped "
          "| sequences with > 10 % swapped |")
    print("|---|---|---|---|---|---|")
    for name, d in table.items():
        print(f"| {name} | {d['n']} | {d['jae_deg']:.2f} | {d['jae_up_to_swap_deg']:.2f} | "
              f"{100 * d['swapped_frames']:.0f} % | {d['sequences_with_swaps']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
