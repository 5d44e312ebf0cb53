"""Automatic initialisation: the poses of frames 0 and 1 from the silhouettes alone (``--init auto``).

1. **Retrieve.** The first K frames' silhouette features (``pftrack.features``) are
   compared, as one chunk, with every run of K consecutive database rows of one
   sequence (the retrieval kernels of :mod:`pftrack.local.retrieval`). The
   ``n_candidates`` closest runs, one per motion frame (the body shapes of a
   motion share its angles), are the candidates: each brings a pose for every
   one of the K frames, with its own motion.
2. **Both leg assignments.** Each candidate is also tried with left and right
   swapped (thighs, shins, upper arms, forearms and the virtual angles), so that
   both assignments of the legs (and arms) are scored whichever the retrieval
   favoured.
3. **Place and score.** Per frame the root is placed so that the posed body
   model's bounding box is centred on the silhouette's; the candidate's score is
   its likelihood energy (Eq. 13, :class:`pftrack.body.score.PoseScorer`)
   summed over the K frames. A candidate is one assignment for all K frames, so
   frames 0 and 1 (and the motion between them) are consistent by construction:
   this is the temporal consistency that picks between assignments whose
   single-frame silhouettes are alike.
4. **Refine.** The best ``refine`` candidates are refined on frames 0 and 1 by
   the tracker's annealed particle search (:func:`pftrack.track.apf.annealed_search`)
   of ``a E_lik + b E_static``, the static prior fitted to the database poses
   nearest the candidate's; the winner has the lowest refined energy of frames 0
   and 1 plus the candidate energy of frames 2..K-1.

Limitation: a binary side-view silhouette of a left/right-symmetric body looks
the same with left and right swapped (the paper's Fig. 5), so the swapped
assignment scores within noise of the true one; ``InitResult.swap_margin``
reports how far apart the two were. See ``docs/video_tracking.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..database import MotionDatabase
from ..errors import PftrackError
from ..features import silhouette_feature
from ..local.prior import fit_static_prior
from ..local.retrieval import DEFAULT_REGION_SIZE, RetrievalIndex, nearest
from ..pose import N_BONES, N_DOF, N_JOINT_ANGLES
from .apf import annealed_search
from .labels import relabel
from .objective import DEFAULT_WEIGHTS, Objective

INIT_FRAMES = 2
DEFAULT_CANDIDATES = 40
DEFAULT_REFINE = 3
DEFAULT_PARTICLES = 200
DEFAULT_LAYERS = 5
# Proposal spread of the refinement: wider than the tracker's per-frame spread, since
# a database pose is a coarser start than a prediction from two known frames.
REFINE_ANGLE_STD = 5.0        # degrees, joint angles
REFINE_VIRTUAL_STD = 2.0      # degrees, virtual angles
REFINE_ROOT_FRAC = 0.02       # fraction of the body height
PRIOR_MIN_STD = 3.0           # degrees; the tracker's floors (TrackerSettings) are wider since 2026-12-22

def swap_left_right(states: np.ndarray) -> np.ndarray:
    """The states with the subject's left and right limbs exchanged (an involution).

    Parameters
    ----------
    states : (..., 14) angles or (..., 16) states

    Returns
    -------
    numpy.ndarray
        Same shape; the angles of each left bone moved to its right bone and back.
    """
    return relabel(states, legs=True, arms=True)


def default_init_frames(fps: float) -> int:
    """Frames scored by the automatic initialisation: about a quarter of a second, 3 to 10."""
    return int(min(10, max(3, round(float(fps) / 4.0))))


@dataclass
class InitResult:
    """The automatic initialisation of a track.

    Attributes
    ----------
    states : (2, 16) states of frames 0 and 1 in the masks' pixels
    row : database row of the winning candidate's frame 0
    sequence : name of that row's database sequence
    frame : that row's frame index within its sequence
    swapped : the candidate was used with left and right swapped
    score : mean likelihood energy of the winner over the scored frames (after refinement)
    swap_margin : energy (summed over the scored frames, before refinement) of the
        winner's left/right swap minus the winner's; near 0 means the silhouettes
        could not tell the two assignments apart
    frames_used : K, frames scored
    candidates : candidate sequences scored (both assignments counted)
    """

    states: np.ndarray
    row: int
    sequence: str
    frame: int
    swapped: bool
    score: float
    swap_margin: float
    frames_used: int
    candidates: int

    def record(self) -> dict:
        """The JSON-serialisable summary written to ``run.json``."""
        return {"kind": "auto", "database_sequence": self.sequence, "database_row": int(self.row),
                "database_frame": int(self.frame), "swapped": bool(self.swapped),
                "score": round(float(self.score), 5), "swap_margin": round(float(self.swap_margin), 5),
                "frames_used": int(self.frames_used), "candidates": int(self.candidates)}


def _bbox_centre(mask: np.ndarray) -> np.ndarray:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return np.array([(cols[0] + cols[-1]) / 2.0, (rows[0] + rows[-1]) / 2.0])


def place_root(body, angles: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(P, 16) states of (P, 14) angles with the root centring the posed model's bounding box on the mask's."""
    a = np.atleast_2d(np.asarray(angles, float))
    s = np.concatenate([a, np.zeros((len(a), 2))], axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        v = np.asarray(body.pose(s)).reshape(len(s), -1, 2)
    centre = (v.min(axis=1) + v.max(axis=1)) / 2.0
    s[:, N_BONES:] = _bbox_centre(mask) - centre
    return s


def _candidates(index: RetrievalIndex, db: MotionDatabase, feats: list[np.ndarray], n: int) -> np.ndarray:
    """Database rows of frame 0 of the ``n`` runs of K rows closest to the K features, one per motion frame."""
    k = len(feats)
    _, d_s = index.chunk_distances([], [index.feature_frame_distance2(f) for f in feats])
    end = np.arange(len(d_s))
    # A run must lie inside its sequence: the kernel clamps at the first row instead.
    d_s = np.where(end - (k - 1) >= index.seq_start, d_s, np.inf)
    if not np.isfinite(d_s).any():
        raise PftrackError(f"the motion database has no sequence of {k} frames or more to initialise from")
    motion_id = {m: i for i, m in enumerate(db.motions)}
    seq_motion = np.array([motion_id[q.motion] for q in db.sequences], np.int64)
    key = seq_motion[db.seq] * (int(db.frame.max()) + 1) + db.frame
    copies = max(1, int(np.bincount(seq_motion).max()))
    cand = nearest(d_s, n * copies)
    _, first = np.unique(key[cand], return_index=True)
    return cand[np.sort(first)][:n] - (k - 1)


def _region_prior(index: RetrievalIndex, db_angles: np.ndarray, angles: np.ndarray, n: int):
    rows = nearest(index.pose_frame_distance(angles[:N_JOINT_ANGLES]), n)
    return fit_static_prior(db_angles[rows, :N_JOINT_ANGLES], min_std=PRIOR_MIN_STD)


def auto_init(masks, db: MotionDatabase, body, n_frames: int | None = None,
              n_candidates: int = DEFAULT_CANDIDATES, refine: int = DEFAULT_REFINE,
              particles: int = DEFAULT_PARTICLES, layers: int = DEFAULT_LAYERS,
              weights: tuple[float, float, float] = DEFAULT_WEIGHTS, seed: int = 0,
              scorer_factory=None, swaps: bool = True) -> InitResult:
    """The poses of frames 0 and 1 of a walk from its first silhouettes and a motion database.

    Parameters
    ----------
    masks : sequence of (H, W) arrays
        The first silhouettes of the track, walking toward +x (mirror a
        right-to-left walk first); frames 0 and 1 must show the person. Frames
        after the first empty one are not used.
    db : MotionDatabase
        The tracker's database (its frame rate should be the frames').
    body : body model
        In the masks' pixel scale (``pose``, ``lengths``, ``height_px``).
    n_frames : int, optional
        K, the frames scored (default :func:`default_init_frames` of the database's fps,
        at most ``len(masks)``).
    n_candidates : int
        Database runs retrieved (each also tried with left and right swapped).
    refine : int
        Best candidates refined on frames 0 and 1.
    particles, layers : int
        Annealed search of the refinement.
    weights : (a, b, c)
        Objective weights (c, the dynamics weight, is unused: frames 0 and 1 have no prediction).
    seed : int
        Seed of the refinement's ``numpy.random.Generator``: the same seed gives the same poses.
    scorer_factory : callable, optional
        (mask, body) -> callable (P, 16) -> (P,) E_lik, as the tracker's; default
        ``PoseScorer(mask, body).score``.
    swaps : bool
        Also try every candidate with left and right swapped (without, only the assignments
        of the database's runs can win; the swaps are still scored for ``swap_margin``).

    Returns
    -------
    InitResult

    Raises
    ------
    PftrackError
        Frame 0 or 1 is missing or shows no silhouette, or the database is too short.
    """
    if scorer_factory is None:
        from ..body.score import PoseScorer

        def scorer_factory(mask, model):
            return PoseScorer(mask, model).score
    masks = list(masks)
    if len(masks) < INIT_FRAMES:
        raise PftrackError("automatic initialisation needs the first two frames")
    for t in range(INIT_FRAMES):
        if not np.asarray(masks[t]).any():
            raise PftrackError(f"frame {t} shows no silhouette: automatic initialisation needs the person "
                               "in frames 0 and 1 (or give their poses with --init labels.json)")
    k = default_init_frames(db.fps) if n_frames is None else int(n_frames)
    k = max(INIT_FRAMES, min(k, len(masks)))
    used = []
    for m in masks[:k]:
        m = np.asarray(m)
        if not m.any():
            break
        used.append(m)
    k = len(used)
    index = RetrievalIndex.build(db, k=k)
    rows0 = _candidates(index, db, [silhouette_feature(m) for m in used], int(n_candidates))
    db_angles = db.angles.astype(np.float64)
    n_c = len(rows0)
    # (2 n_c, K, 14): the candidates as retrieved, then their left/right swaps.
    seqs = db_angles[rows0[:, None] + np.arange(k)[None, :]]
    seqs = np.concatenate([seqs, swap_left_right(seqs)])
    scorers = [scorer_factory(m, body) for m in used]
    states = np.empty((2 * n_c, k, N_DOF))
    energy = np.empty((2 * n_c, k))
    for t in range(k):
        states[:, t] = place_root(body, seqs[:, t], used[t])
        energy[:, t] = np.asarray(scorers[t](states[:, t]), float)
    total = energy.sum(axis=1)
    # Without swaps the swapped runs are still scored, for swap_margin, but never chosen.
    order = np.argsort(total if swaps else np.r_[total[:n_c], np.full(n_c, np.inf)],
                       kind="stable")[:max(1, min(int(refine), 2 * n_c if swaps else n_c))]

    a = weights[0]
    height = float(getattr(body, "height_px", 0.0)) or float(np.asarray(body.lengths)[[2, 3]].sum() * 2.2)
    std = np.empty(N_DOF)
    std[:N_JOINT_ANGLES] = REFINE_ANGLE_STD
    std[N_JOINT_ANGLES:N_BONES] = REFINE_VIRTUAL_STD
    std[N_BONES:] = REFINE_ROOT_FRAC * height
    cov = np.diag(std ** 2)
    rng = np.random.default_rng(seed)
    zeros = np.zeros(N_JOINT_ANGLES)
    best = None
    for c in order:
        refined, e_sum, lik_sum = np.empty((INIT_FRAMES, N_DOF)), 0.0, 0.0
        for t in range(INIT_FRAMES):
            x0 = states[c, t]
            prior = _region_prior(index, db_angles, x0, DEFAULT_REGION_SIZE)
            obj = Objective(scorers[t], prior, None, zeros, zeros, weights)
            r = annealed_search(obj, x0, cov, rng, n_particles=particles, n_layers=layers, extra=x0[None])
            refined[t] = r.state
            e_sum += r.energy
            lik_sum += float(np.asarray(scorers[t](r.state[None]), float)[0])
        e_rest = float(energy[c, INIT_FRAMES:].sum())
        value = e_sum + a * e_rest
        if best is None or value < best[0]:
            best = (value, c, refined, (lik_sum + e_rest) / k)
    _, c, refined, score = best
    partner = c + n_c if c < n_c else c - n_c
    row = int(rows0[c % n_c])
    return InitResult(states=refined, row=row, sequence=db.sequences[int(db.seq[row])].name,
                      frame=int(db.frame[row]), swapped=bool(c >= n_c), score=float(score),
                      swap_margin=float(total[partner] - total[c]), frames_used=k, candidates=2 * n_c)
