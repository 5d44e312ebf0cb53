"""Silhouettes from frames: binary masks used as they are, otherwise background subtraction.

* **Binary frames** (gait datasets ship silhouettes): an input is taken as masks when
  each of its first frames is grey (channels equal to within the JPEG noise) and at
  least 98 % of its pixels lie within 20 % of the grey range of the frame's darkest or
  brightest value (so JPEG ringing is tolerated). Such a frame's foreground is
  :func:`pftrack.io.images.foreground` (the brighter level of a two-level mask, else
  above the middle of its range), as :func:`pftrack.io.read_mask`.
* **Other frames**, three background models, all built from up to ``n_background``
  frames spread evenly over the whole input (a walker crosses the image, so every
  pixel shows the background in most of them):

  - ``median``: their median image, scaled to each frame's light
    (:func:`illumination_gain`); a pixel is foreground when its largest channel
    difference to it exceeds ``max(min_threshold, k * noise)`` (``noise``: robust
    spread of the differences), or its local contrast differs from the
    background's (:func:`local_contrast`: textured clothes on a flat patch of their
    own colour);
  - ``mog2`` / ``knn``: OpenCV's Gaussian-mixture (Zivkovic 2004) and
    K-nearest-neighbours (Zivkovic and van der Heijden 2006) subtractors, trained on
    those frames with the person blanked out by the median background (trained on
    the raw frames they learn a slow walker's clothes as background), then applied
    to every frame in order with a small learning rate (slow light changes are
    followed). Their shadow label (127) counts as background.

  Every model's raw mask then gets the same clean-up (:class:`MaskCleaner`): a
  morphological opening and closing (kernels scaled to the image), the person's
  connected components (the largest, or the one on the previous frame's box, and the
  pieces near it: clutter of the person's own colour cuts a leg off), their holes
  filled (optionally, :func:`temporal_vote` then adds the pixels both neighbouring
  frames hold).
  A main component smaller than ``min_area`` of the image gives an empty mask (the
  frame is marked ``no_silhouette`` by the tracker).
"""

from __future__ import annotations

from typing import Callable, Iterable, Iterator

import cv2
import numpy as np

from ..errors import PftrackError

BINARY_FRACTION = 0.98
BINARY_BAND = 0.2
PROBE_FRAMES = 3
METHODS = ("auto", "binary", "median", "mog2", "knn")
ALIASES = {"background": "median"}      # the name of the median model before MOG2/KNN came
BACKGROUND_MODELS = ("median", "mog2", "knn")
# Chosen on the synthetic walk of tests/test_segmentation.py (JPEG q90, noise sigma 3): OpenCV's
# defaults (16, 400) mark the JPEG ringing around the person as foreground. 800 is a colour distance
# of about 28 grey levels, close to the median model's threshold of 25 on the largest channel.
MOG2_VAR_THRESHOLD = 36.0
KNN_DIST2_THRESHOLD = 800.0
LEARNING_RATE = 0.005
# Blanking the person out of the training frames: a generous foreground by the median model.
BLANK_THRESHOLD = 20.0

Progress = Callable[[int, int], None]


def _grey(img: np.ndarray) -> np.ndarray:
    return img if img.ndim == 2 else img.max(axis=2)


def is_binary_frame(img: np.ndarray) -> bool:
    """Is this frame a (possibly JPEG-compressed) binary mask?"""
    img = np.asarray(img)
    if img.ndim == 3:
        spread = img.max(axis=2).astype(np.int16) - img.min(axis=2)
        if np.mean(spread > 24) > 1 - BINARY_FRACTION:
            return False
    g = _grey(img).astype(np.int16)
    lo, hi = int(g.min()), int(g.max())
    if hi - lo <= 1:
        return True                                   # constant, or a 0/1 mask
    band = BINARY_BAND * (hi - lo)
    near = (g <= lo + band) | (g >= hi - band)
    return bool(near.mean() >= BINARY_FRACTION)


def binarize(img: np.ndarray) -> np.ndarray:
    """A binary frame's foreground as 0/1 uint8 (:func:`pftrack.io.images.foreground`: the brighter
    level of a two-level mask, else above the middle of its darkest and brightest value)."""
    from .images import foreground

    return foreground(img)


def is_binary_input(frames: Iterable[np.ndarray], probe: int = PROBE_FRAMES) -> bool:
    n = 0
    for img in frames:
        if not is_binary_frame(img):
            return False
        n += 1
        if n >= probe:
            break
    return n > 0


def sample_frames(source, n_frames: int, n_background: int = 25,
                  progress: Progress | None = None) -> list[np.ndarray]:
    """Up to ``n_background`` frames spread evenly over the ``n_frames`` of ``source`` (one pass)."""
    want = set(np.linspace(0, n_frames - 1, min(n_background, n_frames)).round().astype(int).tolist())
    picked = []
    for t, img in enumerate(source):
        if t in want:
            picked.append(img)
        if progress:
            progress(t + 1, n_frames)
    return picked


def median_background(source, n_frames: int, n_background: int = 25,
                      progress: Progress | None = None) -> np.ndarray:
    """Median of up to ``n_background`` frames spread evenly over the ``n_frames`` of ``source``."""
    return np.median(np.stack(sample_frames(source, n_frames, n_background, progress)), axis=0).astype(np.uint8)


def largest_component(mask: np.ndarray, min_area: int, fill_holes: bool = True) -> np.ndarray:
    """The largest external contour of ``mask``, filled (holes closed, or with ``fill_holes=False``
    the mask's own pixels inside it); empty if below min_area."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros(mask.shape, np.uint8)
    if not contours:
        return out
    c = max(contours, key=cv2.contourArea)
    if cv2.contourArea(c) < min_area:
        return out
    cv2.drawContours(out, [c], -1, 1, thickness=cv2.FILLED)
    return out if fill_holes else out & (mask > 0)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (0/1) with every background region not connected to the image border set to 1."""
    m = (np.asarray(mask) > 0).astype(np.uint8)
    # Flood the background from a 1-pixel frame round the image: what the flood misses is enclosed.
    padded = np.pad(m, 1)
    flood = padded.copy()
    cv2.floodFill(flood, None, (0, 0), 1)
    return m | (flood[1:-1, 1:-1] == 0).astype(np.uint8)


# A piece of the person split off by clutter (a leg cut where it crosses a patch of its own colour)
# touches the main component's box or the previous frame's box, grown by this fraction of the main
# component's height. 0, because the previous box already carries a piece from the frame before the
# cut, while a margin also keeps the remnants of a cast shadow beside the feet (tests/test_segmentation.py's
# shadow scene, MOG2: mean IoU 0.864 with 0, 0.847 with 0.35; the cluttered scenes: equal).
NEAR_FRACTION = 0.0
# ... and is at least this fraction of the main component's area (smaller ones are speckle).
MIN_PIECE_FRACTION = 0.01

Box = tuple[int, int, int, int]          # x0, y0, x1, y1, exclusive ends


def _overlaps(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _grow(b: Box, margin: float) -> Box:
    m = int(round(margin))
    return b[0] - m, b[1] - m, b[2] + m, b[3] + m


def mask_box(mask: np.ndarray) -> Box | None:
    """The bounding box (x0, y0, x1, y1, ends exclusive) of a mask's pixels, None if it is empty."""
    ys, xs = np.nonzero(np.asarray(mask))
    if not len(ys):
        return None
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def person_components(mask: np.ndarray, min_area: int = 0, previous: Box | None = None,
                      near: float = NEAR_FRACTION, min_piece: float = MIN_PIECE_FRACTION) -> np.ndarray:
    """The person's connected components of a mask: the main one and the pieces near it.

    Clutter cuts a silhouette into pieces (a leg crossing a patch of its own colour
    leaves the foot as a separate blob); keeping only the largest component drops
    them. The main component is the largest one overlapping the previous frame's box
    (the largest overall when there is no previous box or none overlaps); other
    components are kept when they touch the main one's box, or the previous box,
    grown by ``near`` times the main component's height (:data:`NEAR_FRACTION`),
    and are at least ``min_piece`` of its area.

    Parameters
    ----------
    mask : (H, W) array
        Non-zero: foreground.
    min_area : int
        The main component's smallest area, pixels (below it: an empty mask).
    previous : (x0, y0, x1, y1), optional
        The previous frame's person box (:func:`mask_box`).
    near, min_piece : float
        See above.

    Returns
    -------
    (H, W) uint8 0/1
        The kept components' own pixels (holes are not filled here: :func:`fill_holes`).
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    out = np.zeros(m.shape, np.uint8)
    if n <= 1:
        return out
    area = stats[1:, cv2.CC_STAT_AREA]
    boxes = [(int(x), int(y), int(x + w), int(y + h)) for x, y, w, h in stats[1:, :4]]
    order = np.argsort(-area, kind="stable")
    main = int(order[0])
    if previous is not None:
        hit = [int(i) for i in order if _overlaps(boxes[i], previous)]
        main = hit[0] if hit else main
    if area[main] < max(1, min_area):
        return out
    margin = near * (boxes[main][3] - boxes[main][1])
    zones = [_grow(boxes[main], margin)] + ([_grow(previous, margin)] if previous is not None else [])
    keep = [i for i in range(n - 1) if i == main or
            (area[i] >= min_piece * area[main] and any(_overlaps(boxes[i], z) for z in zones))]
    return np.isin(labels, np.asarray(keep) + 1).astype(np.uint8)


def temporal_vote(before: np.ndarray | None, mask: np.ndarray, after: np.ndarray | None) -> np.ndarray:
    """``mask`` with the pixels that both neighbouring frames' masks hold added (a 2-of-3 vote that only adds).

    A static patch of the person's own colour takes a limb out of one frame while
    the limb, moving, is outside the patch in the frames before and after; a full
    majority vote would also erode the fast limbs' edges, so nothing is removed.
    Missing neighbours (the first and last frame) leave the mask as it is.
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    if before is None or after is None:
        return m
    return m | ((np.asarray(before) > 0) & (np.asarray(after) > 0)).astype(np.uint8)


class MaskCleaner:
    """The clean-up of every background model's raw mask.

    Opening (speckle) and closing (small gaps), the person's components
    (:func:`person_components`: the main one, chosen by the previous call's box, and
    the pieces near it), their holes filled. Call it on a sequence's masks in order:
    it remembers the last box.
    """

    def __init__(self, shape: tuple[int, ...], min_area: float = 0.002):
        h, w = shape[:2]
        self.min_area = max(30, int(min_area * h * w))
        r = max(1, round(min(h, w) / 200))
        self.open_k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        self.close_k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (4 * r + 1, 4 * r + 1))
        self.previous: Box | None = None

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        m = cv2.morphologyEx(raw.astype(np.uint8), cv2.MORPH_OPEN, self.open_k)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, self.close_k)
        out = fill_holes(person_components(m, self.min_area, self.previous))
        self.previous = mask_box(out)
        return out


def voted(raw_masks: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    """:func:`temporal_vote` over a stream of masks, one frame behind (each needs the next)."""
    before = current = None
    for nxt in raw_masks:
        if current is not None:
            yield temporal_vote(before, current, nxt)
        before, current = current, nxt
    if current is not None:
        yield temporal_vote(before, current, None)


def illumination_gain(img: np.ndarray, background: np.ndarray, step: int = 4) -> np.ndarray:
    """Per-channel gain of ``img`` over ``background``: the median ratio over a grid of pixels.

    A slow light change scales the whole scene; the person covers a small part of
    it, so the median ignores them. Without this, a few per cent of drift raises
    every pixel's difference and, through the noise estimate, the threshold, and the
    person's faint parts (clothes close to the background) are lost.
    """
    i = np.asarray(img, np.float32)[::step, ::step]
    b = np.asarray(background, np.float32)[::step, ::step]
    if i.ndim == 2:
        i, b = i[..., None], b[..., None]
    gains = []
    for c in range(i.shape[-1]):
        ok = b[..., c] > 10.0                   # dark pixels give unstable ratios
        gains.append(float(np.median(i[..., c][ok] / b[..., c][ok])) if ok.any() else 1.0)
    return np.asarray(gains if np.ndim(img) == 3 else gains[0], np.float32)


def _difference(img: np.ndarray, background: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
    d = np.abs(img.astype(np.float32) - gain * background)
    return d if d.ndim == 2 else d.max(axis=2)


# The texture cue: local contrast (grey-level standard deviation) in a TEXTURE_WINDOW square. A pixel
# is foreground when the frame's and the background's differ by more than their median difference
# (the frame's own noise adds contrast everywhere: a bias, not a spread) plus TEXTURE_MARGIN; then
# eroded by the window, since a window straddling the person's edge differs from the background
# however alike the colours. 2.5 grey levels: on seed 1 of the cluttered scenes of docs/video_tracking.md
# (noise sigma 4, median difference 0.5) the mean IoU is 0.857 with it; fixed thresholds of 3 and 4
# (before the palette below) gave 0.858 and 0.811, and a fixed threshold does not follow the noise.
TEXTURE_WINDOW = 7
TEXTURE_MARGIN = 2.5


def local_contrast(img: np.ndarray, window: int = TEXTURE_WINDOW) -> np.ndarray:
    """(H, W) float32 standard deviation of the grey level (mean of the channels) in a ``window`` square."""
    g = np.asarray(img, np.float32)
    g = g.mean(axis=2) if g.ndim == 3 else g
    m = cv2.blur(g, (window, window))
    return np.sqrt(np.maximum(cv2.blur(g * g, (window, window)) - m * m, 0.0))


# The person's palette: colours in COLOUR_BINS levels per channel; a bin is the person's when it holds
# at least COLOUR_SHARE of the colour-foreground pixels seen so far (decayed by PALETTE_DECAY a frame),
# so a colour hidden in this frame (trousers on a patch of their colour) still counts.
COLOUR_BINS = 8
COLOUR_SHARE = 0.02
PALETTE_DECAY = 0.9


def colour_bins(img: np.ndarray) -> np.ndarray:
    """(H, W) int: each pixel's coarse colour bin (:data:`COLOUR_BINS` levels per channel)."""
    q = np.asarray(img).astype(np.int32) // (256 // COLOUR_BINS)
    if q.ndim == 2:
        return q
    return np.ravel_multi_index(tuple(np.moveaxis(q, -1, 0)), (COLOUR_BINS,) * q.shape[-1])


def grow_bins(worn: np.ndarray, channels: int) -> np.ndarray:
    """Flat 0/1 bin flags grown by one bin along every channel (neighbouring shades count)."""
    cube = worn.reshape((COLOUR_BINS,) * channels)
    out = cube.copy()
    for axis in range(channels):
        for shift in (1, -1):
            rolled = np.roll(cube, shift, axis=axis)
            edge = [slice(None)] * channels
            edge[axis] = 0 if shift == 1 else -1          # no wrap-around from the last bin to the first
            rolled[tuple(edge)] = 0
            out |= rolled
    return out.reshape(-1)


# The shadow cue of the median model: a foreground pixel whose colour is the background's darkened
# (each channel's ratio to the background, scaled to the frame's light, between SHADOW_RATIO, and the
# three ratios within SHADOW_CHROMA of each other: a cast shadow dims the light, not the hue; Cucchiara
# et al. 2003 in RGB) is background. Chosen on tests/test_segmentation.py's shadow scene (ratio 0.6).
SHADOW_RATIO = (0.35, 0.9)
SHADOW_CHROMA = 0.12


def shadow_pixels(img: np.ndarray, background: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
    """0/1 pixels of a colour frame that look like the background under a cast shadow (see SHADOW_RATIO)."""
    if img.ndim != 3:
        return np.zeros(img.shape[:2], np.uint8)
    b = np.asarray(gain, np.float32) * background.astype(np.float32)
    ratio = img.astype(np.float32) / np.maximum(b, 1.0)
    level = ratio.mean(axis=2)
    spread = ratio.max(axis=2) - ratio.min(axis=2)
    lit = b.min(axis=2) > 20.0                    # a dark background gives no reliable ratio
    return ((level >= SHADOW_RATIO[0]) & (level <= SHADOW_RATIO[1]) & (spread <= SHADOW_CHROMA)
            & lit).astype(np.uint8)


class BackgroundSegmenter:
    """Foreground masks of frames against a fixed (median) background image.

    A pixel is foreground when its colour differs from the background's (scaled to
    the frame's light) or, with ``texture``, when its local contrast does
    (:func:`local_contrast`) and the background there has a colour of the person's
    palette (learnt from the pixels found by colour, frame after frame): clothes of
    the background's colour but with a texture (stripes, folds) crossing a flat
    patch are lost by the colour alone. With ``shadows``, foreground by colour that is the
    background darkened (:func:`shadow_pixels`) is background. Call it on a sequence's frames in order.
    """

    def __init__(self, background: np.ndarray, min_threshold: float = 25.0, k: float = 4.0,
                 min_area: float = 0.002, texture: bool = True, shadows: bool = True):
        self.background = background.astype(np.int16)
        self.min_threshold = min_threshold
        self.k = k
        self.clean = MaskCleaner(background.shape, min_area)
        self.texture = local_contrast(background) if texture else None
        self.shadows = shadows
        self._background_bins = colour_bins(background)
        self._palette: np.ndarray | None = None
        self._erode = np.ones((TEXTURE_WINDOW, TEXTURE_WINDOW), np.uint8)
        self._worn: np.ndarray | None = None          # the last frame's background pixels of a worn colour bin

    def raw(self, img: np.ndarray) -> np.ndarray:
        """The thresholded difference to the background scaled to the frame's light, before the clean-up."""
        gain = illumination_gain(img, self.background)
        d = _difference(img, self.background, gain)
        noise = 1.4826 * float(np.median(d)) + 1.0
        fg = (d > max(self.min_threshold, self.k * noise)).astype(np.uint8)
        if self.shadows:
            fg &= 1 - shadow_pixels(img, self.background, gain)
        coloured = self._person_coloured(img, fg)
        if self.texture is None:
            return fg
        dt = np.abs(local_contrast(img) - float(np.mean(gain)) * self.texture)
        tex = (dt > float(np.median(dt)) + TEXTURE_MARGIN).astype(np.uint8)
        # Only where the background has a colour the person wears: elsewhere the colour cue decides,
        # and the texture cue's band along every edge would fill the gaps between thin limbs.
        tex &= coloured
        return fg | cv2.erode(tex, self._erode)

    def _person_coloured(self, img: np.ndarray, fg: np.ndarray) -> np.ndarray:
        """Background pixels of (a shade next to) a colour of the person's palette, 0/1."""
        channels = 1 if img.ndim == 2 else img.shape[2]
        seen = np.bincount(colour_bins(img)[fg > 0], minlength=COLOUR_BINS ** channels).astype(float)
        self._palette = seen if self._palette is None else PALETTE_DECAY * self._palette + seen
        total = self._palette.sum()
        worn = ((self._palette >= COLOUR_SHARE * total) & (total > 0)).astype(np.uint8)
        self._worn = worn[self._background_bins]
        return grow_bins(worn, channels)[self._background_bins]

    def __call__(self, img: np.ndarray) -> np.ndarray:
        return self.clean(self.raw(img))

    def observe(self, img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's mask and its **unobservable** pixels, both (H, W) uint8 0/1.

        Unobservable: outside the mask, where the background's colour is in a bin of the person's
        palette (not the neighbouring shades the texture cue also takes: on the cluttered scenes
        those add pixels along the person's outline in frames without any camouflage). Had the
        person been there in that colour, the colour cue could not have seen it (a shirt crossing a
        poster of its colour), so those pixels say nothing about where the person is not
        (:func:`pftrack.track.tracker.fill_unobservable`).
        """
        mask = self(img)
        return mask, self._worn & (mask == 0)


class SubtractorSegmenter:
    """Foreground masks by an OpenCV background subtractor (``mog2`` or ``knn``), frames in order.

    Parameters
    ----------
    kind : {"mog2", "knn"}
    training : list of images
        Frames spread over the input, person included.
    background : image
        Their median: the person is blanked out of the training frames with it.
    learning_rate : float
        The subtractor's learning rate while segmenting (0: a frozen model).
    """

    def __init__(self, kind: str, training: list[np.ndarray], background: np.ndarray,
                 learning_rate: float = LEARNING_RATE, min_area: float = 0.002):
        n = max(1, len(training))
        if kind == "mog2":
            self.subtractor = cv2.createBackgroundSubtractorMOG2(
                history=n, varThreshold=MOG2_VAR_THRESHOLD, detectShadows=True)
        elif kind == "knn":
            self.subtractor = cv2.createBackgroundSubtractorKNN(
                history=n, dist2Threshold=KNN_DIST2_THRESHOLD, detectShadows=True)
        else:
            raise PftrackError(f"unknown background subtractor {kind!r} (mog2 or knn)")
        self.kind = kind
        self.learning_rate = float(learning_rate)
        self.clean = MaskCleaner(background.shape, min_area)
        median = BackgroundSegmenter(background, min_threshold=BLANK_THRESHOLD, shadows=False)
        grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * self.clean.close_k.shape[0] - 1,) * 2)
        bg = background
        for img in training:
            person = cv2.dilate(median.raw(img), grow) > 0
            self.subtractor.apply(np.where(person[..., None] if img.ndim == 3 else person, bg, img),
                                  learningRate=-1)

    def raw(self, img: np.ndarray) -> np.ndarray:
        """The subtractor's foreground (shadows, value 127, are background), before the clean-up."""
        return (self.subtractor.apply(img, learningRate=self.learning_rate) == 255).astype(np.uint8)

    def __call__(self, img: np.ndarray) -> np.ndarray:
        return self.clean(self.raw(img))


def resolve_method(source, method: str = "auto") -> str:
    """The segmentation used: ``binary``, ``median``, ``mog2`` or ``knn`` (``auto`` probes the frames)."""
    method = ALIASES.get(method, method)
    if method not in METHODS:
        raise PftrackError(f"unknown silhouette method {method!r} (one of {', '.join(METHODS)})")
    if method == "auto":
        method = "binary" if is_binary_input(source) else "median"
    return method


def silhouettes(source, method: str = "auto", n_background: int = 25,
                progress: Progress | None = None, vote: bool = False,
                shadows: bool = True) -> tuple[str, Iterator[np.ndarray]]:
    """The kind of segmentation used (``binary`` or ``background``) and the masks of ``source``.

    Parameters
    ----------
    source : re-iterable of images
        :mod:`pftrack.io.sources`; ``len(source)`` frames.
    method : str
        ``auto``, ``binary``, ``median`` (alias ``background``), ``mog2`` or ``knn``
        (:func:`resolve_method` tells which one ``auto`` picks).
    n_background : int
        Frames the background models are built from.
    progress : callable, optional
        ``progress(done, total)`` during the pass that builds the background model.
    vote : bool
        Add :func:`temporal_vote`'s pixels to the segmented masks. Off by default: on
        the walks of tests/test_segmentation.py (15 fps) it lowers the mean IoU from
        0.90 to 0.88 (the legs' positions before and after overlap outside the
        current legs), and on the cluttered scenes of docs/video_tracking.md (colour
        cue only) it did not help (mean IoU 0.80 either way).
    shadows : bool
        ``median``: a pixel that is the background darkened is background (:func:`shadow_pixels`);
        ``mog2`` and ``knn`` have their own shadow label and ignore this.

    Returns
    -------
    kind : str
        ``binary`` or ``background``.
    masks : iterator of (H, W) uint8 0/1 arrays
        Streamed, one per frame.
    """
    if vote:
        kind, masks = _segmented(source, method, n_background, progress, shadows, observe=False)
        return kind, voted(masks) if kind == "background" else masks
    kind, pairs = observed_silhouettes(source, method, n_background, progress, shadows)
    return kind, (m for m, _ in pairs)


def observed_silhouettes(source, method: str = "auto", n_background: int = 25,
                         progress: Progress | None = None,
                         shadows: bool = True) -> tuple[str, Iterator[tuple[np.ndarray, np.ndarray | None]]]:
    """:func:`silhouettes`, each mask with its unobservable pixels (:meth:`BackgroundSegmenter.observe`).

    Returns
    -------
    kind : str
        ``binary`` or ``background``.
    pairs : iterator of (mask, unobservable)
        ``unobservable`` is a (H, W) uint8 0/1 array for the ``median`` model, None for the
        others (binary frames, OpenCV's subtractors: no palette of the person's colours).
    """
    return _segmented(source, method, n_background, progress, shadows, observe=True)


def _segmented(source, method, n_background, progress, shadows, observe: bool):
    method = resolve_method(source, method)
    if method == "binary":
        masks = (binarize(img) for img in source)
        return "binary", ((m, None) for m in masks) if observe else masks
    picked = sample_frames(source, len(source), n_background, progress)
    bg = np.median(np.stack(picked), axis=0).astype(np.uint8)
    if method == "median":
        seg = BackgroundSegmenter(bg, shadows=shadows)
        return "background", (seg.observe(img) for img in source) if observe else (seg(img) for img in source)
    seg = SubtractorSegmenter(method, picked, bg)
    return "background", ((seg(img), None) for img in source) if observe else (seg(img) for img in source)
