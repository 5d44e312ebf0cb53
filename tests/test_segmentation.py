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
from pftrack.io.silhouettes import (ALIASES, BACKGROUND_MODELS, BackgroundSegmenter, MaskCleaner,
                                    SubtractorSegmenter, fill_holes, illumination_gain, local_contrast, mask_box,
                                    median_background, person_components, resolve_method, shadow_pixels, silhouettes,
                                    temporal_vote, voted)
from pftrack.synthetic import TROUSERS_BGR, cluttered_scene, walking_scene

N = 20
FPS = 15.0
PAD = 24
# Measured by `python tests/test_segmentation.py` (this file's scenes): smallest per-frame IoU median 0.86,
# mog2 0.86, knn 0.85; with the shadow median 0.83 (0.72 without its shadow cue), mog2 0.82, knn 0.82.
# The errors are mostly the JPEG halo one or two pixels round the person.
MIN_IOU = 0.8
# The shadow's fraction called foreground (mean over frames), measured: median 0.13 (1.00 without its shadow
# cue), mog2 0.13, knn 0.09.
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


def test_shadows_are_background_for_every_model(shadow_scene):
    frames, truth, shadows = shadow_scene
    frac = {}
    for method in BACKGROUND_MODELS:
        masks = list(silhouettes(frames, method)[1])
        frac[method] = float(np.mean([m[s > 0].mean() for m, s in zip(masks, shadows)]))
        ious = [iou(m, t) for m, t in zip(masks, truth)]
        assert min(ious) >= MIN_IOU, (method, np.round(ious, 3))
    assert max(frac.values()) < MAX_SHADOW_FG, frac
    # Without its shadow cue the median model keeps the shadow, so the check can fail.
    masks = list(silhouettes(frames, "median", shadows=False)[1])
    assert np.mean([m[s > 0].mean() for m, s in zip(masks, shadows)]) > 0.9


def test_shadow_pixels_are_the_background_dimmed_not_recoloured():
    bg = np.full((40, 80, 3), (150, 120, 100), np.uint8)
    img = bg.copy()
    img[5:15, 5:15] = (90, 72, 60)          # every channel x 0.6: a shadow
    img[5:15, 25:35] = (135, 60, 30)        # darker, but x 0.9, 0.5, 0.3: another colour
    img[5:15, 45:55] = (30, 24, 20)         # x 0.2: too dark for a shadow (a black object)
    img[5:15, 65:75] = (75, 72, 60)         # x 0.5, 0.6, 0.6: dimmed, hue nearly kept
    sh = shadow_pixels(img, bg)
    assert sh[5:15, 5:15].all() and sh[5:15, 65:75].all()
    assert not sh[5:15, 25:35].any() and not sh[5:15, 45:55].any()
    assert not sh[20:, :].any()              # the background itself is no shadow (ratio 1)
    assert not shadow_pixels(img, bg, gain=0.6)[5:15, 5:15].any()   # the light dimmed to 0.6: ratio 1 there
    assert not shadow_pixels(img[..., 0], bg[..., 0]).any()   # grey frames: no colour, no cue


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


def _figure():
    """A hand-made person: a body blob with a hole, a foot cut off below it, a speck and a far blob."""
    raw = np.zeros((120, 100), np.uint8)
    raw[10:70, 30:60] = 1                    # body
    raw[30:40, 40:50] = 0                    # a hole
    raw[80:95, 35:50] = 1                    # the foot, cut off by a patch of its own colour
    raw[2:4, 5:7] = 1                        # a speck
    raw[60:100, 85:99] = 1                   # clutter far away, smaller than the body
    return raw


def test_fill_holes_closes_enclosed_background_only():
    raw = _figure()
    f = fill_holes(raw)
    assert f[30:40, 40:50].all() and f[70:80, :80].sum() == 0     # the hole is filled, the gap to the foot is not
    assert (f >= raw).all() and f.sum() == raw.sum() + 100


def test_person_components_keep_the_pieces_near_the_person():
    raw = _figure()
    keep = person_components(raw, min_area=30, near=0.2)
    assert keep[10:70, 30:60].sum() == raw[10:70, 30:60].sum()  # body (hole not filled here)
    assert keep[80:95, 35:50].all()                              # the foot, 10 px below: kept
    assert not person_components(raw, 30)[80:95, 35:50].any()    # by default only what touches the box
    assert (person_components(raw, 30, previous=(30, 10, 60, 95)) == keep).all()  # ... or the previous one
    assert keep[2:4, 5:7].sum() == 0 and keep[:, 80:].sum() == 0  # speck and far clutter: dropped
    assert not person_components(raw, min_area=5000).any()
    assert mask_box(keep) == (30, 10, 60, 95) and mask_box(np.zeros((3, 3))) is None


def test_person_components_follow_the_previous_box():
    """When the clutter is the largest blob, the previous frame's box picks the person."""
    raw = np.zeros((120, 200), np.uint8)
    raw[10:110, 120:190] = 1                 # a big static patch
    raw[20:80, 20:50] = 1                    # the person, smaller
    keep = person_components(raw, 30, previous=(18, 18, 52, 82))
    assert keep[20:80, 20:50].all() and keep[:, 100:].sum() == 0
    assert person_components(raw, 30)[10:110, 120:190].all()     # no previous box: the largest


def test_cleaner_keeps_the_cut_off_foot_and_fills_the_hole():
    clean = MaskCleaner(_figure().shape)
    whole = _figure()
    whole[70:80, 35:50] = 1                  # the frame before: the leg not yet cut
    clean(whole)
    out = clean(_figure())
    assert out[30:40, 40:50].all() and out[82:93, 37:48].all()
    assert out[:5].sum() == 0 and out[:, 80:].sum() == 0
    assert clean.previous == mask_box(out)


def test_temporal_vote_adds_what_both_neighbours_hold():
    a = np.zeros((10, 10), np.uint8)
    a[2:8, 2:8] = 1
    b = a.copy()
    b[4:6, 4:6] = 0                          # a flicker hole in the middle frame
    b[0, 9] = 1                              # a pixel only the middle frame has: kept (the vote only adds)
    out = temporal_vote(a, b, a)
    assert (out == (a | b)).all()
    assert (temporal_vote(None, b, a) == b).all()
    stream = list(voted([a, b, a]))
    assert len(stream) == 3 and (stream[1] == out).all() and (stream[0] == a).all()
    assert list(voted([])) == []


def test_illumination_drift_is_divided_out():
    """The light up 10 %: the gain is found, and a faint person (18 levels off) is still foreground."""
    rng = np.random.default_rng(0)
    bg = rng.uniform(90, 160, (80, 60, 3)).astype(np.uint8)
    img = bg.astype(float) * 1.1
    img[20:60, 20:40] += 30.0                 # the person, 30 levels above the brighter scene
    img = np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)
    np.testing.assert_allclose(illumination_gain(img, bg), 1.1, atol=0.01)
    raw = BackgroundSegmenter(bg).raw(img)
    assert raw[20:60, 20:40].mean() > 0.95 and raw[:15].mean() < 0.01


def test_cluttered_scene_walks_right_to_left_past_its_own_colours():
    """The benchmark scene of docs/video_tracking.md ("Cluttered scenes"): its truth is in the frames' pixels."""
    sc = cluttered_scene(12, 30.0, seed=0)
    frames, masks, joints = sc["frames"], sc["masks"], sc["joints"]
    H, W = masks.shape[1:]
    assert len(frames) == 12 and frames[0].shape == (H, W, 3) and H % 2 == 0 and W % 2 == 0
    xs = [np.nonzero(m)[1].mean() for m in masks]
    assert xs[-1] < xs[0] - 5                                   # right to left
    root = joints[:, 0].round().astype(int)
    assert all(masks[k, y, x] for k, (x, y) in enumerate(root))  # the root lies on the silhouette
    x0, y0, x1, y1, colour = sc["rects"][0]
    assert np.abs(np.array(colour) - TROUSERS_BGR).max() < 25    # a patch of the trousers' colour
    inside = frames[0][y0:y1, x0:x1][~masks[0, y0:y1, x0:x1].astype(bool)]
    assert np.abs(inside.mean(axis=0) - np.array(colour) * 0.94).max() < 8   # the light starts 6 % down


def test_striped_clothes_on_a_flat_patch_of_their_colour_are_found_by_texture():
    """Colour alone misses a striped figure (12 levels) on a flat patch of its colour; local contrast,
    where the background has a colour of the person's palette (seen in an earlier frame), finds it."""
    rng = np.random.default_rng(1)
    bg = np.full((90, 180, 3), 150, np.uint8)
    bg[:, :90] = (110, 75, 50)                 # a flat patch of the trousers' colour
    yy, xx = np.mgrid[0:90, 0:180]

    def frame(x0):
        img = bg.astype(float) + rng.normal(0, 2, bg.shape)
        person = (yy >= 20) & (yy < 70) & (xx >= x0) & (xx < x0 + 30)
        img[person] = (110, 75, 50) + 12 * np.sin((xx + yy)[person] / 3.0)[:, None]
        return np.clip(img, 0, 255).astype(np.uint8), person

    assert local_contrast(bg)[:, 5:80].max() < 1e-3
    seen, _ = frame(130)                       # over the grey: found by colour, its colours learnt
    img, person = frame(30)                    # over the patch of its colour
    assert local_contrast(img)[30:60, 35:55].min() > 3
    colour_only = BackgroundSegmenter(bg, texture=False)
    colour_only.raw(seen)
    assert colour_only.raw(img)[person].mean() < 0.1
    seg = BackgroundSegmenter(bg)
    assert seg.raw(seen)[25:65, 135:155].all()
    both = seg.raw(img)
    assert both[25:65, 35:55].mean() > 0.95                   # the inside: found
    assert both[~person].mean() < 0.01                        # no halo beyond the figure (the erosion)
    assert BackgroundSegmenter(bg).raw(img)[person].mean() < 0.1    # no palette yet: colour only


def test_unobservable_pixels_are_the_background_of_the_persons_colours():
    """A flat figure (two colours) crossing a patch of its shirt's colour: the colour cue misses the
    shirt there, and exactly the patch's pixels outside the mask are unobservable; the grey background,
    of no colour the person wears, is not."""
    rng = np.random.default_rng(2)
    shirt, trousers = (40, 140, 220), (140, 60, 40)
    bg = np.full((100, 200, 3), 128, np.uint8)
    bg[10:50, 60:140] = shirt                   # a poster of the shirt's colour
    yy, xx = np.mgrid[0:100, 0:200]

    def frame(x0):
        img = bg.astype(float) + rng.normal(0, 2, bg.shape)
        top = (yy >= 15) & (yy < 55) & (xx >= x0) & (xx < x0 + 20)
        legs = (yy >= 55) & (yy < 95) & (xx >= x0) & (xx < x0 + 20)
        img[top], img[legs] = shirt, trousers
        return np.clip(img, 0, 255).astype(np.uint8), top

    seg = BackgroundSegmenter(bg, texture=False)
    for x0 in (160, 150):                       # over the grey first: the palette learns both colours
        img, top = frame(x0)
        mask, hidden = seg.observe(img)
        assert mask[top].mean() > 0.95 and not hidden[:, 150:].any()
    img, top = frame(90)                        # the shirt over the poster
    mask, hidden = seg.observe(img)
    poster = np.zeros(bg.shape[:2], bool)
    poster[10:50, 60:140] = True
    assert mask[top & poster].mean() < 0.05     # the colour cue cannot see it ...
    np.testing.assert_array_equal(hidden > 0, poster & (mask == 0))   # ... and says so, there only
    assert hidden.dtype == np.uint8 and set(np.unique(hidden)) <= {0, 1}


def test_observed_silhouettes_pair_each_mask_with_its_unobservable_pixels(scene):
    from pftrack.io.silhouettes import observed_silhouettes

    frames = scene[0][:6]
    kind, pairs = observed_silhouettes(frames, "median")
    pairs = list(pairs)
    assert kind == "background" and len(pairs) == 6
    masks = list(silhouettes(frames, "median")[1])
    for (m, u), want in zip(pairs, masks):
        np.testing.assert_array_equal(m, want)              # the masks are silhouettes' own
        assert u.shape == m.shape and not (u.astype(bool) & m.astype(bool)).any()
    for method in ("mog2", "binary"):
        src = frames if method == "mog2" else [np.where(m[..., None] > 0, 255, 0).astype(np.uint8) for m in masks]
        assert all(u is None for _, u in observed_silhouettes(src, method)[1])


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
