"""Building body models from a rendered frame or from a real annotated frame.

Two sources, one construction (``docs/body_models.md``):

- :func:`build_from_render`: a render folder written by ``pftrack render --parts``
  gives each part's full (unoccluded) mask and the true joints;
- :func:`build_from_annotation`: a silhouette mask and the 15 joints clicked on it;
  the silhouette is split into parts by nearest bone, and an arm hidden behind
  the torso is replicated from the visible one (paper Fig. 3).

Either way each part's outline is its mask's largest external contour, the
deformable model resamples it to K points and binds it to the part's two bones
(:mod:`pftrack.body.skinning`), the cardboard model fits a trapezoid per bone
(:mod:`pftrack.body.cardboard`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import ParseError, PftrackError
from ..fileio import read_json
from ..pose import BONE_CHILD, BONE_INDEX, BONE_PARENT, BONE_TABLE, JOINTS, PARTS, angles_from_joints, pack_state
from .cardboard import build_cardboard
from .contours import canonical_contour, chord_extent, largest_contour
from .model import KINDS, PART_BONES, PART_CHAINS, BodyModel, DeformableModel
from .skinning import DEFAULT_BAND, binding_weights, bone_frames, joint_axis, local_coords

#: Default vertices per part contour of the deformable model.
DEFAULT_K = 64
#: A limb whose region is smaller than this fraction of its partner's counts as hidden.
HIDDEN_RATIO = 0.4
_LIMB_PAIRS = (("l_arm", "r_arm"), ("l_leg", "r_leg"))


# -- shared construction ---------------------------------------------------------------------

def _joint(joints: np.ndarray, name: str) -> np.ndarray:
    return joints[JOINTS.index(name)]


def _check_joints(joints, where) -> np.ndarray:
    j = np.asarray(joints, float)
    if j.shape != (len(JOINTS), 2) or not np.isfinite(j).all():
        raise PftrackError(f"{where}: need the 15 joints as finite (x, y) pixels")
    return j


def joint_width(contour, joints, part: str) -> float:
    """The part's width across its middle joint (chord perpendicular to the joint's bisector axis)."""
    angles, lengths, _ = angles_from_joints(joints)
    e, _ = bone_frames(angles)
    b1, b2 = (BONE_INDEX[b] for b in PART_BONES[part])
    axis = joint_axis(e[b1], e[b2])
    ch = chord_extent(contour, _joint(joints, PART_CHAINS[part][1]), np.array([-axis[1], axis[0]]))
    if ch is None or ch[1] - ch[0] <= 0:
        # The joint lies off the outline (bad annotation): fall back to a plausible limb width.
        return 0.25 * float(min(lengths[b1], lengths[b2])) + 1.0
    return float(ch[1] - ch[0])


def bind_part(contour, joints, part: str, k: int, band: float = DEFAULT_BAND):
    """Resample a part outline to K points and bind it to the part's two bones.

    Returns
    -------
    local : (K, 2, 2) ndarray
        Each vertex's (along, across) coordinates in the first and second bone's frame.
    weights : (K,) ndarray
        The second bone's weights.
    """
    j0, j1, j2 = (_joint(joints, n) for n in PART_CHAINS[part])
    verts = canonical_contour(contour, j0, j2, k)
    angles, _, _ = angles_from_joints(joints)
    e, n = bone_frames(angles)
    b1, b2 = (BONE_INDEX[b] for b in PART_BONES[part])
    local = np.stack([local_coords(verts, joints[BONE_PARENT[b]], e[b], n[b]) for b in (b1, b2)], axis=1)
    w = binding_weights(verts, j1, joint_axis(e[b1], e[b2]), band * joint_width(contour, joints, part))
    return local, w


def build_model(kind: str, contours: dict, joints, height_px: float, k: int = DEFAULT_K,
                band: float = DEFAULT_BAND, source: dict | None = None,
                replicate: dict | None = None) -> BodyModel:
    """A body model from part outlines at a source pose.

    Parameters
    ----------
    kind : {"deformable", "cardboard"}
    contours : dict
        Part -> (N, 2) outline, frame pixels (a part in ``replicate`` may be absent).
    joints : (15, 2) array_like
        Source joints, frame pixels.
    height_px : float
        Silhouette height in the source frame.
    k : int
        Vertices per part contour (deformable).
    band : float
        Blend band in widths of the part across its middle joint (deformable).
    source : dict, optional
        Provenance stored in the file.
    replicate : dict, optional
        Hidden part -> visible part: the hidden part takes the visible part's
        outline in its bones' local frames (paper Fig. 3).
    """
    if kind not in KINDS:
        raise PftrackError(f"unknown body model kind {kind!r}; use one of {', '.join(KINDS)}")
    if not (isinstance(k, (int, np.integer)) and k >= 8):
        raise PftrackError(f"K (vertices per part contour) must be an integer >= 8, got {k!r}")
    j = _check_joints(joints, "build_model")
    replicate = dict(replicate or {})
    angles, lengths, root = angles_from_joints(j)
    source = dict(source or {})
    source.update(state=[round(float(v), 6) for v in pack_state(angles, root)],
                  replicated={h: v for h, v in replicate.items()})
    widths = {p: joint_width(contours[p], j, p) for p in PARTS if p not in replicate}
    if kind == "cardboard":
        return build_cardboard(contours, j, height_px, widths, source, replicate)
    local = np.empty((len(PARTS), k, 2, 2))
    weights = np.empty((len(PARTS), k))
    for i, p in enumerate(PARTS):
        if p not in replicate:
            local[i], weights[i] = bind_part(contours[p], j, p, k, band)
    for hidden, visible in replicate.items():
        # Same shape in the hidden limb's own bone frames: it appears where its bones are.
        local[PARTS.index(hidden)] = local[PARTS.index(visible)]
        weights[PARTS.index(hidden)] = weights[PARTS.index(visible)]
    return DeformableModel(np.asarray(lengths, float), float(height_px), local, weights, source)



def _height(mask: np.ndarray) -> float:
    rows = np.flatnonzero(mask.any(1))
    return float(rows[-1] - rows[0] + 1)


# -- from a render folder --------------------------------------------------------------------

def read_mask_png(path: str | Path) -> np.ndarray:
    """A binary (bool) mask from an image file; see :func:`pftrack.io.images.read_mask`."""
    from ..io.images import read_mask

    return read_mask(path).astype(bool)


def build_from_render(render_dir: str | Path, frame: int = 0, kind: str = "deformable",
                      K: int = DEFAULT_K, band: float = DEFAULT_BAND) -> BodyModel:
    """Build a body model from one frame of a render folder (``pftrack render --parts``).

    Parameters
    ----------
    render_dir : path
        Folder with ``parts/<part>/<frame>.png``, ``frames/<frame>.png`` and ``truth.csv``.
    frame : int
        Frame index (row of ``truth.csv`` whose ``frame`` equals it).
    kind : {"deformable", "cardboard"}
    K : int
        Vertices per part contour (deformable).
    band : float
        Blend band in joint widths (deformable).

    Raises
    ------
    PftrackError
        Missing files (e.g. rendered without ``--parts``), unknown frame, empty part mask.
    """
    from ..posesio import read_poses_csv

    d = Path(render_dir)
    if not d.is_dir():
        raise PftrackError(f"render folder not found: {d}")
    if not (d / "parts").is_dir():
        raise PftrackError(f"{d} has no parts/ folder: render it with `pftrack render --parts`")
    table = read_poses_csv(d / "truth.csv")
    rows = np.flatnonzero(table.frame == int(frame))
    if rows.size == 0:
        raise PftrackError(f"{d / 'truth.csv'} has no frame {frame} (frames {int(table.frame.min())}"
                           f"..{int(table.frame.max())})")
    joints = _check_joints(table.joints[rows[0]], f"{d / 'truth.csv'} frame {frame}")
    name = f"{int(frame):06d}.png"
    masks = {p: read_mask_png(d / "parts" / p / name) for p in PARTS}
    for p, m in masks.items():
        if not m.any():
            raise PftrackError(f"{d / 'parts' / p / name} is empty: part {p} is not in frame {frame}")
    source = {"type": "render", "path": str(d), "frame": int(frame)}
    return build_from_part_masks(masks, joints, kind, K, band, source)


def build_from_part_masks(part_masks: dict, joints, kind: str = "deformable", K: int = DEFAULT_K,
                          band: float = DEFAULT_BAND, source: dict | None = None) -> BodyModel:
    """Build a body model from the five part masks of one frame and its 15 true joints.

    Parameters
    ----------
    part_masks : dict
        Part name (``pftrack.pose.PARTS``) -> (H, W) mask (the renderer's ``part_masks``
        of one frame: each part's full, unoccluded extent).
    joints : (15, 2) array
        True joint positions in the masks' pixels.
    """
    masks = {p: np.asarray(part_masks[p]) > 0 for p in PARTS}
    for p, m in masks.items():
        if not m.any():
            raise PftrackError(f"part mask {p} is empty")
    joints = _check_joints(np.asarray(joints, float), "joints")
    union = np.logical_or.reduce(list(masks.values()))
    contours = {p: largest_contour(m, f"part mask {p}") for p, m in masks.items()}
    return build_model(kind, contours, joints, _height(union), K, band, source or {"type": "part_masks"})


# -- from a real annotated frame -------------------------------------------------------------

def read_joints_json(path: str | Path) -> np.ndarray:
    """The 15 joints of an annotated frame, (15, 2) (x, y) pixels, y down.

    Accepted forms: ``{"joints": {"root": [x, y], ..., "r_wrist": [x, y]}}`` (all
    15 names of ``pftrack.pose.JOINTS``), ``{"joints": [[x, y], ...]}`` or a bare
    list of 15 ``[x, y]`` in ``JOINTS`` order.

    Raises
    ------
    ParseError
        Naming the file and what is wrong.
    """
    path = Path(path)
    d = read_json(path)
    j = d.get("joints") if isinstance(d, dict) else d
    if isinstance(d, dict) and j is None:
        raise ParseError(path, "missing field 'joints' (an object joint name -> [x, y], or a list of 15 [x, y])")
    if isinstance(j, dict):
        unknown = sorted(set(j) - set(JOINTS))
        if unknown:
            raise ParseError(path, f"unknown joint name(s) {', '.join(map(repr, unknown[:3]))}; "
                                   f"expected {', '.join(JOINTS)}")
        missing = [n for n in JOINTS if n not in j]
        if missing:
            raise ParseError(path, f"missing joint(s) {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}")
        items = [(n, j[n]) for n in JOINTS]
    elif isinstance(j, list):
        if len(j) != len(JOINTS):
            raise ParseError(path, f"expected a list of {len(JOINTS)} [x, y] joints in the order "
                                   f"{', '.join(JOINTS)}; got {len(j)} entries")
        items = list(zip(JOINTS, j))
    else:
        raise ParseError(path, "'joints' must be an object joint name -> [x, y] or a list of 15 [x, y]")
    out = np.empty((len(JOINTS), 2))
    for i, (n, v) in enumerate(items):
        ok = (isinstance(v, (list, tuple)) and len(v) == 2
              and all(isinstance(c, (int, float)) and not isinstance(c, bool) and abs(c) <= 1e300 for c in v))
        if not ok:
            raise ParseError(path, f"joint {n}: expected [x, y] with two finite numbers, got {v!r}"[:160])
        out[i] = v
    return out


def _segment_distance(px: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    den = float(ab @ ab)
    t = np.zeros(len(px)) if den < 1e-12 else np.clip((px - a) @ ab / den, 0.0, 1.0)
    return np.linalg.norm(px - (a + t[:, None] * ab), axis=1)


#: The part each bone's pixels go to; the virtual bones run inside the trunk, so they are the torso's.
BONE_OWNER = tuple(b.part if b.part != "virtual" else "torso" for b in BONE_TABLE)


#: The hand's reach beyond the wrist, as a fraction of the forearm's length.
HAND_EXTENSION = 0.35
#: Typical half-widths of the bones' flesh as fractions of the person's height (side view).
#: Distances are measured in these units, so an arm lying over the trunk claims
#: a strip about its own width, not every trunk pixel nearer to it than to the spine.
BONE_RADIUS_FRAC = {"torso": 0.085, "head": 0.05, "thigh": 0.045, "shin": 0.033,
                    "upper_arm": 0.027, "forearm": 0.023, "virtual": 0.085}


def _bone_radius_frac(name: str) -> float:
    if name.startswith("v_"):
        return BONE_RADIUS_FRAC["virtual"]
    return BONE_RADIUS_FRAC[name.split("_", 1)[1] if name[:2] in ("l_", "r_") else name]


def split_parts(mask, joints) -> dict:
    """Split a silhouette into the five parts by nearest bone.

    Each pixel goes to the part owning the bone that minimises ``d_b / r_b``:
    ``d_b`` the distance to the bone segment, ``r_b`` a typical half-width of
    that bone (:data:`BONE_RADIUS_FRAC` times the silhouette's height). The
    virtual bones run inside the trunk, so they belong to the torso.

    Parameters
    ----------
    mask : (H, W) array_like
        Silhouette, nonzero = foreground.
    joints : (15, 2) array_like

    Returns
    -------
    dict
        Part -> (H, W) bool mask; their union is the silhouette. An arm over
        the trunk belongs to both the arm and the torso. Ties between bones at
        the same place (two overlapping arms) go to the bone listed first.
    """
    m = np.asarray(mask) != 0
    j = np.asarray(joints, float)
    ys, xs = np.nonzero(m)
    if ys.size == 0:
        return {p: np.zeros(m.shape, bool) for p in PARTS}
    px = np.stack([xs, ys], axis=1).astype(float)
    height = float(ys.max() - ys.min() + 1)
    ends = j[BONE_CHILD].copy()
    for b in ("l_forearm", "r_forearm"):
        # The hand hangs beyond the wrist joint: the forearm's segment reaches over it.
        i = BONE_INDEX[b]
        ends[i] += HAND_EXTENSION * (j[BONE_CHILD[i]] - j[BONE_PARENT[i]])
    radius = np.array([_bone_radius_frac(b.name) for b in BONE_TABLE]) * height
    rel = np.stack([_segment_distance(px, j[BONE_PARENT[i]], ends[i]) for i in range(len(BONE_TABLE))]) \
        / radius[:, None]
    owner = np.array([PARTS.index(p) for p in BONE_OWNER])[np.argmin(rel, axis=0)]
    torso_bones = np.array([p == "torso" for p in BONE_OWNER])
    # The trunk under an arm is still trunk: the torso also keeps the arm pixels within its radius,
    # so its outline has no arm-shaped notch once the arm swings away.
    in_trunk = rel[torso_bones].min(axis=0) <= 1.0
    out = {}
    for i, p in enumerate(PARTS):
        sel = owner == i
        if p == "torso":
            sel |= in_trunk & np.isin(owner, [PARTS.index("l_arm"), PARTS.index("r_arm")])
        pm = np.zeros(m.shape, bool)
        pm[ys[sel], xs[sel]] = True
        out[p] = pm
    return out


def _largest_area(mask: np.ndarray) -> float:
    if not mask.any():
        return 0.0
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    return float(stats[1:, cv2.CC_STAT_AREA].max())


def hidden_limbs(part_masks: dict, ratio: float = HIDDEN_RATIO) -> dict:
    """Hidden limb -> visible partner, for limbs whose visible region is under ``ratio`` of the partner's.

    A limb's visible region is its largest connected region outside the torso
    part: the strip an arm claims over the trunk says nothing about its shape.
    """
    out = {}
    visible = {p: _largest_area(part_masks[p] & ~part_masks["torso"]) for pair in _LIMB_PAIRS for p in pair}
    for a, b in _LIMB_PAIRS:
        if visible[a] < ratio * visible[b]:
            out[a] = b
        elif visible[b] < ratio * visible[a]:
            out[b] = a
    return out


def build_from_annotation(mask_png: str | Path, joints_json: str | Path, kind: str = "deformable",
                          K: int = DEFAULT_K, band: float = DEFAULT_BAND,
                          hidden_ratio: float = HIDDEN_RATIO) -> BodyModel:
    """Build a body model from a real frame: its silhouette and its 15 annotated joints.

    The silhouette is split into parts by nearest bone (:func:`split_parts`);
    each part's outline is its largest contour. A limb whose region is under
    ``hidden_ratio`` of its partner's (an arm behind the torso, a leg behind
    the other) is replicated from the partner in its own bones' frames (Fig. 3).

    Parameters
    ----------
    mask_png : path
        Silhouette image (nonzero = foreground).
    joints_json : path
        Joints file (:func:`read_joints_json`).
    kind, K, band : see :func:`build_model`
    hidden_ratio : float

    Raises
    ------
    ParseError
        A bad mask or joints file.
    PftrackError
        Empty silhouette, or both limbs of a pair (or the torso) missing.
    """
    mask = read_mask_png(mask_png)
    if not mask.any():
        raise PftrackError(f"{mask_png}: the silhouette is empty")
    joints = read_joints_json(joints_json)
    h, w = mask.shape
    if (joints[:, 0] < -w).any() or (joints[:, 0] > 2 * w).any() or (joints[:, 1] < -h).any() \
            or (joints[:, 1] > 2 * h).any():
        raise ParseError(joints_json, f"joints lie far outside the {w}x{h} mask {mask_png}; "
                                      "are they in that image's pixels (x right, y down)?")
    parts = split_parts(mask, joints)
    if not parts["torso"].any():
        raise PftrackError(f"{mask_png}: no silhouette pixel is nearest to the torso; check the joints")
    replicate = hidden_limbs(parts, hidden_ratio)
    for a, b in _LIMB_PAIRS:
        if not parts[a].any() and not parts[b].any():
            raise PftrackError(f"{mask_png}: neither {a} nor {b} has silhouette pixels; check the joints")
    contours = {p: largest_contour(parts[p], f"part {p}") for p in PARTS if p not in replicate}
    source = {"type": "annotation", "mask": str(mask_png), "joints": str(joints_json)}
    return build_model(kind, contours, joints, _height(mask), K, band, source, replicate)


#: The width factors a generic body model is fitted over (relative to its own), geometric steps of ~10 %.
WIDTH_FACTORS = np.geomspace(0.7, 1.5, 9)


def fit_width(model, masks, states, factors=WIDTH_FACTORS):
    """Widen or narrow a body model to the observed silhouettes, by the likelihood.

    The model's height already matches the person's (it is built or scaled to the
    silhouette height); its width is chosen as the factor, among ``factors``, whose
    widened model (:meth:`widened`: every contour's distance across its bones
    scaled) has the lowest summed E_lik over the given frames at the given poses.

    Parameters
    ----------
    model : DeformableModel or CardboardModel
    masks : sequence of (H, W) arrays, the observed silhouettes (non-zero = person)
    states : (F, 16) array_like, the poses of those frames (e.g. the initial ones)
    factors : sequence of float

    Returns
    -------
    (model, factor, energies)
        The fitted model, its width factor and the summed energy of every factor tried.
    """
    from .score import PoseScorer

    states = np.asarray(states, float)
    energies = []
    for f in factors:
        m = model.widened(float(f))
        energies.append(float(sum(PoseScorer(mask, m).score(x[None])[0] for mask, x in zip(masks, states))))
    k = int(np.argmin(energies))
    return model.widened(float(factors[k])), float(factors[k]), energies
