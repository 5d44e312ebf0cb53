"""The input kind: a video of a walker crossing the frame, or aligned gait silhouettes.

Gait-recognition datasets (CASIA-B, OU-MVLP, GREW; OpenGait's pretreatment) ship side-view
silhouettes already cropped to the person, scaled to a fixed height (64 or 128 px) and
centred on the column centroid in a square frame: the person touches the top and bottom
of every frame and never moves across it. Such an input gives the walking direction no
centroid motion to follow (:mod:`pftrack.video.direction` decides it from the shape), and
its scale changes a little from frame to frame (each frame is scaled to the full height;
the likelihood scales every silhouette to its canonical height, so the body model at the
first frame's height follows it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .options import check_choice

INPUT_KINDS = ("auto", "video", "aligned")
MIN_FRAMES = 3             # fewer silhouettes than this say nothing about the kind
TOUCH_FRACTION = 0.02      # of the frame height: "touches" the top or bottom row (resizing blurs a pixel)
STILL_FRACTION = 0.02      # of the frame width: the most the centroid moves in an aligned input
STILL_MIN_PX = 2.0


@dataclass(frozen=True)
class InputKind:
    """The kind an input is tracked as and why (``run.json`` ``input_kind``)."""

    kind: str              # video or aligned
    chosen: str            # option (--input-kind) or detected
    evidence: dict

    @property
    def aligned(self) -> bool:
        return self.kind == "aligned"

    def record(self) -> dict:
        return {"kind": self.kind, "chosen": self.chosen, **self.evidence}


def aligned_evidence(masks: list[np.ndarray]) -> dict:
    """What the detection looks at in the first masks.

    Returns
    -------
    dict
        ``frames`` (non-empty masks looked at), ``touch_top_bottom`` (fraction of them whose
        silhouette reaches within 2 % of the frame height of both the top and the bottom row)
        and ``centroid_travel_px`` (range of the centroid's x over them).
    """
    full = [m for m in masks if m.any()]
    if not full:
        return {"frames": 0, "touch_top_bottom": 0.0, "centroid_travel_px": None}
    H = full[0].shape[0]
    tol = max(1, round(TOUCH_FRACTION * H))
    touching, xs = 0, []
    for m in full:
        rows = np.flatnonzero(m.any(axis=1))
        touching += rows[0] <= tol and rows[-1] >= H - 1 - tol
        xs.append(float(np.nonzero(m)[1].mean()))
    return {"frames": len(full), "touch_top_bottom": round(touching / len(full), 3),
            "centroid_travel_px": round(max(xs) - min(xs), 2)}


def detect_kind(masks: list[np.ndarray]) -> str:
    """``aligned`` when every silhouette touches the frame's top and bottom and the centroid does not
    travel (at most 2 % of the frame width, 2 px at least); otherwise ``video``."""
    ev = aligned_evidence(masks)
    if ev["frames"] < MIN_FRAMES:
        return "video"
    width = next(m for m in masks if m.any()).shape[1]
    still = ev["centroid_travel_px"] <= max(STILL_MIN_PX, STILL_FRACTION * width)
    return "aligned" if ev["touch_top_bottom"] == 1.0 and still else "video"


def input_kind(masks: list[np.ndarray], choice: str = "auto") -> InputKind:
    """The kind of an input from its first masks, or as chosen (``--input-kind``; an unknown one
    raises PftrackError)."""
    check_choice("input kind", choice, INPUT_KINDS)
    ev = aligned_evidence(masks)
    if choice != "auto":
        return InputKind(choice, "option", ev)
    return InputKind(detect_kind(masks), "detected", ev)


def unknown_rate_warning(name: str, kind: InputKind, fps: float, fps_source: str) -> str | None:
    """The warning for aligned silhouettes tracked at a rate nothing gave (``fps_source`` database or
    default, :func:`pftrack.video.source.frame_rate_source`), else None."""
    if not kind.aligned or fps_source not in ("database", "default"):
        return None
    return (f"warning: {name}: the frame rate of these aligned silhouettes is unknown; tracked at {fps:g} fps "
            f"(the {fps_source} rate): pass --fps, and mind that gait datasets often keep only every n-th frame")
