"""Background models of `pftrack track`: median, MOG2 and KNN against the rendered masks.

A gait-model walk rendered at 150 px is composited on a textured, noisy background
(person bluish, per-frame sensor noise, JPEG quality 90): the true foreground is the
rendered mask. A second version adds a moving cast shadow (the background darkened
to 60 % beside the feet), which MOG2 and KNN must call background.
"""

import cv2
import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.io.silhouettes import (ALIASES, BACKGROUND_MODELS, MaskCleaner, SubtractorSegmenter,
                                    median_background, resolve_method, silhouettes)
from pftrack.synthetic import walking_scene

N = 20
FPS = 15.0
PAD = 24
# Measured by `python tests/test_segmentation.py` (this file's scenes): smallest per-frame IoU median 0.86,
# mog2 0.86, knn 0.85; with the shadow median 0.73, mog2 0.83, knn 0.84. The errors are mostly the JPEG
# halo one or two pixels round the person.
MIN_IOU = 0.8
# The shadow's fraction called foreground (mean over frames), measured: median 1.00, mog2 0.13, knn 0.09.
MAX_SHADOW_FG = 0.2


def iou(a, b):
    a, b = np.asarray(a) > 0, np.asarray(b) > 0
    return (a & b).sum() / max(1, (a | b).sum())


def _scene(seed=11, shadow=False):
    sc = walking_scene(N, FPS, seed=seed, height_px=150, pad=PAD, shadow=shadow)
    frames = []
    for f in sc["frames"]:
        ok, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 90])
        frames.append(cv2.imdecode(buf, cv2.IMREAD_COLOR))
    return frames, sc["masks"], sc["shadows"]


@pytest.fixture(scope="module")
def scene():
    return _scene()


@pytest.fixture(scope="module")
def shadow_scene():
    return _scene(shadow=True)


@pytest.mark.parametrize("method", BACKGROUND_MODELS)
def test_background_models_match_rendered_masks(scene, method):
    frames, truth, _ = scene
    kind, masks = silhouettes(frames, method)
    masks = list(masks)
    assert kind == "background" and len(masks) == N
    assert all(m.dtype == np.uint8 and set(np.unique(m)) <= {0, 1} for m in masks)
    ious = [iou(m, t) for m, t in zip(masks, truth)]
    assert min(ious) >= MIN_IOU, (method, np.round(ious, 3))


def test_shadows_are_background_for_mog2_and_knn(shadow_scene):
    frames, truth, shadows = shadow_scene
    frac = {}
    for method in BACKGROUND_MODELS:
        masks = list(silhouettes(frames, method)[1])
        frac[method] = float(np.mean([m[s > 0].mean() for m, s in zip(masks, shadows)]))
        if method != "median":
            ious = [iou(m, t) for m, t in zip(masks, truth)]
            assert min(ious) >= MIN_IOU, (method, np.round(ious, 3))
    # The median model has no notion of shadow: it keeps the shadow, so the check can fail.
    assert frac["median"] > 0.9, frac
    assert frac["mog2"] < MAX_SHADOW_FG and frac["knn"] < MAX_SHADOW_FG, frac


def test_shadow_label_is_not_foreground():
    """The subtractor's 127 (shadow) is background in the raw mask, 255 foreground."""
    bg = np.full((40, 60, 3), 150, np.uint8)
    seg = SubtractorSegmenter("mog2", [bg] * 10, bg)
    img = bg.copy()
    img[10:30, 5:20] = 90                    # darker, same hue: a shadow (ratio 0.6)
    img[10:30, 35:50] = (200, 40, 40)        # a different colour: foreground
    raw = seg.raw(img)
    assert raw[15:25, 8:17].sum() == 0 and raw[15:25, 38:47].all()


def test_auto_picks_binary_for_masks_and_median_otherwise(scene):
    frames, truth, _ = scene
    assert resolve_method(list(truth * 255)) == "binary"
    assert resolve_method(frames) == "median"
    assert resolve_method(frames, "background") == "median" == ALIASES["background"]
    with pytest.raises(PftrackError, match="unknown silhouette method"):
        resolve_method(frames, "mog3")


def test_background_pass_reports_progress(scene):
    frames, _, _ = scene
    seen = []
    median_background(frames, N, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(k + 1, N) for k in range(N)]


def test_cleaner_keeps_the_largest_component_filled():
    raw = np.zeros((100, 100), np.uint8)
    raw[20:80, 30:60] = 1
    raw[40:50, 40:50] = 0                    # a hole
    raw[5:9, 90:95] = 1                      # a speck
    clean = MaskCleaner(raw.shape)(raw)
    assert clean[40:50, 40:50].all() and clean[22:78, 32:58].all()     # corners are rounded by the opening
    assert clean[:, 85:].sum() == 0 and clean[:15].sum() == 0


if __name__ == "__main__":
    # The figures quoted above and in docs/video_tracking.md: `python tests/test_segmentation.py`.
    for label, shadow in (("plain", False), ("shadow", True)):
        frames, truth, shadows = _scene(shadow=shadow)
        for method in BACKGROUND_MODELS:
            masks = list(silhouettes(frames, method)[1])
            ious = [iou(m, t) for m, t in zip(masks, truth)]
            extra = (f", shadow called foreground {np.mean([m[s > 0].mean() for m, s in zip(masks, shadows)]):.2f}"
                     if shadow else "")
            print(f"{label:6s} {method:6s} IoU min {min(ious):.3f} mean {np.mean(ious):.3f}{extra}")
