"""The frame loop of Sec. 2.4 (Steps 1-5) behind one interface for both search methods.

Per frame t, with the previous estimates and the prediction y_t:

1. retrieve the local region (chunked query, Eq. 5-7);
2. fit the local static prior N(r_t, R_t);
3. fit the local AR(2) model used for frame t+1 (or keep the global one);
4. search the MAP state of O = a E_lik + b E_static + c E_dyn from
   p0 = p_{t-1} + COM(I_t) - COM(I_{t-1}), v0 = v_{t-1}, x0 = y_t,
   with the optimizer or the annealed particle search;
5. predict y_{t+1} = A x_t + B x_{t-1}.

A frame whose energy is far above the track's running level, or whose search
is degenerate (every particle invalid or all energies equal, or a non-finite
optimum), or whose silhouette is far smaller than the running level (area or
height: a limb lost to the segmentation), is first **coasted**: searched again
with the static prior and the dynamics weighted up (``coast_gain``), so the pose
follows the motion rather than the damaged silhouette, and marked ``coast``; for
at most ``coast_frames`` frames in a row, or ``coast_incomplete_frames`` while the
silhouettes stay incomplete (re-initialising from a fragment of the person would
fit the fragment). A frame still lost after that is marked
``lost``; the tracker then re-initialises from the database
by the silhouette chunk alone and, if that explains the frame better, marks it
``reinit``. A frame with an empty silhouette is ``no_silhouette`` (no estimate,
NaN state) and the track resumes from the last two estimates after it.

A start on incomplete silhouettes (clutter, a person entering the frame) is
**rewound** after the last frame: the frames before the first run of whole
silhouettes are tracked again backward from the track ``rewind`` frames past
them, over the database played backward (:mod:`.rewind`).

The left/right labels (docs/tracking.md, "Labels") are kept by three named steps:

- **robust start** (frames 0 and 1): each limb of the given poses is checked
  against the silhouette and the database region (:mod:`.start`);
- **labels by continuity** at a re-initialisation: of the four labellings of the
  re-initialised pose, the one the frame's full objective (with the dynamics
  from the last estimates) prefers (:func:`_continuous_labels`);
- **track-level labels** after the last frame: a Viterbi decision over the legs' and
  the arms' labels together for the whole track (:func:`.labels.joint_labels`; the
  legs' alone, :func:`.labels.consistent_labels`, for the cardboard model), decided
  again where the legs bounced (met and parted on the same side, :func:`.labels.leg_bounces`);
  frames it exchanged are ``relabel`` and listed in ``TrackResult.labels``.

The local priors are Huber-robust (``robust_k``): learned from other people, they
must not overrule a pose the silhouette clearly supports.
"""

from __future__ import annotations

import itertools
import time
from collections import deque
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Iterable, Sequence

import numpy as np

from .._mask_kernels import mask_counts
from ..database import MotionDatabase
from ..errors import PftrackError
from ..features import feature_from_counts, silhouette_feature
from ..local.dynamics import ARModel, fit_ar2, fit_global_ar2, region_clip_array, region_clips
from ..local.prior import fit_static_prior
from ..local.retrieval import (DEFAULT_ALPHA, DEFAULT_REGION_SIZE, FrameDistanceCache,
                               RetrievalIndex, nearest, nearest_distinct)
from ..pose import BONE_TABLE, N_BONES, N_DOF, N_JOINT_ANGLES
from ..posesio import PoseTable
from .apf import (DEFAULT_ESS_FRACTION, DEFAULT_LAYERS, DEFAULT_SHRINK,
                  annealed_search)
from .labels import consistent_labels, joint_labels, label_variants, relabel
from .rewind import incomplete_start, splice_backward
from .objective import Objective, default_weights
from .polish import LIMB_RANGES, LIMBS, limb_bones, limb_offsets, polish_track
from .optimizer import DEFAULT_MAX_EVALS, optimize_map
from .calibration import DEFAULT_SPREAD_CALIBRATION, calibrate_spread
from .partitioned import (DEFAULT_COARSE_LAYERS, DEFAULT_REFINE_COARSE_SWEEPS, DEFAULT_REFINE_START,
                          DEFAULT_REFINE_STEP, DEFAULT_REFINE_SUCCESS_FACTOR, DEFAULT_REFINE_SWEEPS,
                          DEFAULT_STAGE_LAYERS, DEFAULT_STAGES, PARTITIONED_PARTICLES, REFINE_STARTS,
                          partitioned_search)
from .restarts import combine_tracks
from .start import repair_start_pose

METHODS = ("apf", "optimizer")
SEARCHES = ("partitioned", "flat")
DYNAMICS = ("local", "global")


# The joint angles of the arms, from the bone table's parts.
_ARM_ANGLES = [i for i, b in enumerate(BONE_TABLE[:N_JOINT_ANGLES]) if b.part in ("l_arm", "r_arm")]
_SHIN_ANGLES = [i for i, b in enumerate(BONE_TABLE[:N_JOINT_ANGLES]) if b.name in ("l_shin", "r_shin")]
# Seconds of the first frames held for rewinding an incomplete start (the video job reads two ahead).
REWIND_HOLD_S = 2.0

# The static prior's floors (degrees: torso, head and legs; arms) by what the database holds of the
# tracked person, each chosen on training trials under its protocol (docs/tracking.md, "The static
# prior's floors"). A user's subject is never in the shipped database ("unseen", the default); a
# database with the person's other trials ("seen", the paper's leave-trial-out) has their own poses
# in every region, and there the tight prior is the right one.
PRIOR_FLOORS = {"unseen": (5.0, 20.0), "seen": (3.0, None)}


def prior_floor_settings(subject_in_database: bool) -> dict:
    """The ``TrackerSettings`` fields of the static prior's floors for a database that holds the
    tracked person's other trials (``True``) or no trial of them (``False``, the default)."""
    legs, arms = PRIOR_FLOORS["seen" if subject_in_database else "unseen"]
    return {"prior_min_std": legs, "prior_min_std_arms": arms}


#: Search efforts of the partitioned apf search. "default" is the budget chosen for the
#: experiment's time target (a third of the optimizer's time); "thorough" is a slower one for
#: figures read off whole gait cycles (knee and hip flexion curves), chosen on six gait tracks of
#: trials outside the report's six (docs/gait_analysis.md, "A thorough search"): a larger budget,
#: a wider leg floor (it only pays with the larger budget), a looser AR(2) noise floor (the local
#: dynamics are other people's too) and the mean of two restarts.
EFFORTS = ("default", "thorough")
# The compass as when this was chosen (docs/gait_analysis.md, "A thorough search"): six sweeps, all at full
# resolution.
THOROUGH_SEARCH = {"particles": 600, "stage_layers": 3, "restarts": 2, "dynamics_min_std": 3.0,
                   "refine_sweeps": 6, "refine_coarse_sweeps": 0, "refine_start": "best"}
THOROUGH_LEG_FLOOR = 8.0


def effort_settings(effort: str, subject_in_database: bool = False) -> dict:
    """The ``TrackerSettings`` fields of a search effort (:data:`EFFORTS`), the prior floors included.

    Parameters
    ----------
    effort : {"default", "thorough"}
    subject_in_database : bool
        The database holds the tracked person's other trials: the tight "seen" floors, which
        "thorough" keeps (its wider leg floor was chosen for people the database has never seen).

    Returns
    -------
    dict
        Fields to pass to :class:`TrackerSettings` (explicit settings given after them win).
    """
    if effort not in EFFORTS:
        raise PftrackError(f"unknown search effort {effort!r} (choose {', '.join(EFFORTS)})")
    kw = prior_floor_settings(subject_in_database)
    if effort == "thorough":
        kw.update(THOROUGH_SEARCH)
        if not subject_in_database:
            kw["prior_min_std"] = THOROUGH_LEG_FLOOR
    return kw


def _group_floor(base: float, groups) -> float | np.ndarray:
    """``base`` for every joint angle, or a vector with each ``(angles, floor)`` group's own floor
    where it is not None."""
    groups = [(idx, f) for idx, f in groups if f is not None]
    if not groups:
        return base
    floor = np.full(N_JOINT_ANGLES, float(base))
    for idx, f in groups:
        floor[idx] = f
    return floor


def dynamics_floor(s: "TrackerSettings") -> float | np.ndarray:
    """The AR(2) noise floor in degrees of settings ``s``: one for all angles, or with the shins' own."""
    return _group_floor(s.dynamics_min_std, [(_SHIN_ANGLES, s.dynamics_min_std_shins)])


def _prior_floor(s) -> float | np.ndarray:
    """The static prior's floor in degrees: one for all angles, or with the arms' and the shins' own."""
    return _group_floor(s.prior_min_std, [(_ARM_ANGLES, s.prior_min_std_arms), (_SHIN_ANGLES, s.prior_min_std_shins)])


@dataclass
class TrackerSettings:
    """Settings of a track (all have defaults chosen on training data; see docs/tracking.md)."""

    method: str = "apf"
    dynamics: str = "local"
    region_size: int = DEFAULT_REGION_SIZE
    alpha: float = DEFAULT_ALPHA
    weights: tuple[float, float, float] | None = None   # None: the body model kind's default
    search: str = "partitioned"      # apf: anneal the body's parts in turn, or all 16 DOF at once ("flat")
    particles: int = PARTITIONED_PARTICLES     # apf: particles per layer (chosen for the partitioned search)
    layers: int = DEFAULT_LAYERS      # apf "flat": annealing layers
    stage_layers: int = DEFAULT_STAGE_LAYERS    # apf "partitioned": layers per stage
    stages: tuple[str, ...] = DEFAULT_STAGES
    refine_sweeps: int = DEFAULT_REFINE_SWEEPS  # apf "partitioned": compass-search sweeps on the best particle
    coarse_layers: int = DEFAULT_COARSE_LAYERS  # apf "partitioned": first layers scored on the half-resolution region
    refine_momentum: bool = False     # apf "partitioned": a DOF the last compass sweep improved probed one way only
    refine_coarse_sweeps: int = DEFAULT_REFINE_COARSE_SWEEPS  # apf "partitioned": first compass sweeps at half resolution
    refine_step: float = DEFAULT_REFINE_STEP   # apf "partitioned": first compass steps / the proposal's std
    # apf "partitioned": factor on the compass step of a DOF its sweep improved (1: kept; the others' halve)
    refine_success_factor: float = DEFAULT_REFINE_SUCCESS_FACTOR
    refine_anchor: bool = False       # apf "partitioned": try each part back at the prediction before the compass
    refine_start: str = DEFAULT_REFINE_START  # apf "partitioned": the compass from the best particle, the prediction or both
    # apf: per joint angle (a, b) of the reported spread sqrt((a sd)^2 + b^2) (track.calibration); None: raw
    spread_calibration: tuple | None = DEFAULT_SPREAD_CALIBRATION
    ess_fraction: float = DEFAULT_ESS_FRACTION
    diffusion_shrink: float = DEFAULT_SHRINK
    # Degrees added in quadrature to the static prior's variances: the torso, head and legs', and
    # the arms' own (None: the same); PRIOR_FLOORS["unseen"]. The local prior comes from other people,
    # and the arms over the trunk are barely seen, so a tight prior holds them to other people's swing.
    prior_min_std: float = PRIOR_FLOORS["unseen"][0]
    prior_min_std_arms: float | None = PRIOR_FLOORS["unseen"][1]
    prior_min_std_shins: float | None = None    # the shins' own floor (None: prior_min_std's)
    dynamics_min_std: float = 2.0     # degrees added in quadrature to the AR(2) noise
    dynamics_min_std_shins: float | None = None   # the shins' own (None: dynamics_min_std)
    distinct_region: bool = True      # one example per motion frame (shapes share angles)
    proposal_inflation: float = 2.0   # proposal std = inflation x dynamics noise std
    min_angle_std: float = 1.5        # degrees, floor of the proposal's joint-angle std
    virtual_std: float = 2.0          # degrees, proposal std of the virtual angles
    root_std_frac: float = 0.01       # proposal std of the root, fraction of body height
    max_evals: int = DEFAULT_MAX_EVALS
    refine_evals: int = 0             # apf: polish the best particle with this many Powell evaluations
    restarts: int = 1                 # track this many times (seeds seed, seed + 1, ...), write the mean (track.restarts)
    robust_k: float = 5.0             # Huber threshold (Mahalanobis) of E_static and E_dyn; 0: Gaussian
    lost_factor: float = 4.0          # E_lik above lost_factor x running median ...
    lost_min: float = 1.5             # ... and above this (region px^2) -> lost
    lost_window: int = 10
    relabel: bool = True              # track-level left/right decision (labels.joint_labels)
    # Whether that decision takes the arms too, coupled to the legs (labels.joint_labels), or the legs
    # alone (labels.consistent_labels); None: by body kind, the deformable model's tracks only. The
    # cardboard model's legs exchange 20-40 % of their frames leave-subject-out, and arms that follow
    # them got worse (docs/tracking.md, "Labels", step 4).
    couple_arms: bool | None = None
    repair_start: bool = True         # check each limb of the start poses (start.repair_start_pose)
    reinit_labels: bool = True        # a re-initialised pose takes the labelling that continues the motion
    coast_frames: int = 3             # a lost or incomplete frame is coasted, at most this many in a row ...
    coast_incomplete_frames: int = 30  # ... in a run an incomplete silhouette joined (>= coast_frames); both 0: never
    coast_gain: float = 100.0         # coasting: E_static and E_dyn weighted up by this (100: about the prediction)
    coast_area: float = 0.8           # a silhouette under this fraction of its running area ...
    coast_height: float = 0.85        # ... or height (both over the predicted model's, lost_window good frames)
    # An incomplete start (frame 0 smaller than coast_area / coast_height of the first seconds' whole
    # silhouettes) is tracked again backward from this many frames past its end (track.rewind); 0: never.
    rewind: int = 10
    # Where the segmentation says a pixel could not have shown the person (the background has a colour
    # the person wears, Tracker.track's ``unobservable``), E_lik takes the body posed at the frame's
    # start (the prediction) as seen there (fill_unobservable); False: those pixels count as background.
    # Off: on the cluttered scenes it helped the typical track and hurt some (docs/video_tracking.md,
    # "Unobservable pixels").
    fill_unobservable: bool = False
    # Limb groups ("legs", "arms") the silhouettes correct after the track, each limb's thigh and shin
    # (upper arm and forearm) by the bounded offsets that E_lik alone chooses frame by frame (track.polish):
    # the local models of other people held subject 07's straight trailing knee bent; (): none. None: both
    # groups with a deformable body built from the person's parts (own_body), none with the default body or
    # one built from an annotated frame (their outlines are not the person's parts: the pass made those
    # tracks worse) or the cardboard model (not measured); the video job also turns it off for the
    # silhouettes it segments itself (clutter).
    polish: tuple[str, ...] | None = None
    polish_shrink_sd: float = 20.0    # degrees: the standard deviation of the polish offsets' size cost

    def __post_init__(self):
        if self.method not in METHODS:
            raise PftrackError(f"unknown search method {self.method!r} (choose {', '.join(METHODS)})")
        if self.search not in SEARCHES:
            raise PftrackError(f"unknown apf search {self.search!r} (choose {', '.join(SEARCHES)})")
        if self.dynamics not in DYNAMICS:
            raise PftrackError(f"unknown dynamics {self.dynamics!r} (choose {', '.join(DYNAMICS)})")
        if not (isinstance(self.restarts, (int, np.integer)) and self.restarts >= 1):
            raise PftrackError(f"restarts must be an integer >= 1, got {self.restarts!r}")
        if self.restarts > 1 and self.method == "optimizer":
            raise PftrackError("restarts are for the particle search: the optimizer's track does not depend on "
                               "the seed, so each restart would repeat it")
        if self.region_size < 3:
            raise PftrackError(f"the local region needs at least 3 examples, got {self.region_size}")
        floors = [f for f in (self.prior_min_std, self.prior_min_std_arms, self.prior_min_std_shins,
                              self.dynamics_min_std, self.dynamics_min_std_shins) if f is not None]
        if not all(np.isfinite(f) and f > 0.0 for f in floors):
            raise PftrackError(f"the static prior's and the AR(2) noise's floors must be positive degrees, got "
                               f"prior_min_std {self.prior_min_std}, prior_min_std_arms {self.prior_min_std_arms}, "
                               f"prior_min_std_shins {self.prior_min_std_shins}, dynamics_min_std "
                               f"{self.dynamics_min_std} and dynamics_min_std_shins {self.dynamics_min_std_shins}")
        if self.refine_start not in REFINE_STARTS:
            raise PftrackError(f"unknown compass start {self.refine_start!r} (choose {', '.join(REFINE_STARTS)})")
        if not (self.refine_step > 0.0 and 0.0 < self.refine_success_factor <= 4.0):
            raise PftrackError(f"the compass needs refine_step > 0 and 0 < refine_success_factor <= 4, got "
                               f"{self.refine_step} and {self.refine_success_factor}")
        if min(self.coast_frames, self.coast_incomplete_frames) < 0 or self.coast_gain < 1.0:
            raise PftrackError(f"coasting needs coast_frames >= 0, coast_incomplete_frames >= 0 and "
                               f"coast_gain >= 1, got {self.coast_frames}, {self.coast_incomplete_frames} "
                               f"and {self.coast_gain}")
        if not (0.0 <= self.coast_area <= 1.0 and 0.0 <= self.coast_height <= 1.0):
            raise PftrackError(f"coast_area and coast_height are fractions of the running level (0 to 1), got "
                               f"{self.coast_area} and {self.coast_height}")
        groups = self.polish or ()
        if isinstance(groups, str) or any(g not in LIMBS for g in groups) or len(set(groups)) != len(groups):
            raise PftrackError(f"polish takes distinct limb groups among {', '.join(LIMBS)}, got {self.polish!r}")
        if not self.polish_shrink_sd > 0.0:
            raise PftrackError(f"the polish needs polish_shrink_sd > 0, got {self.polish_shrink_sd}")


@dataclass
class TrackResult:
    """Per-frame outputs of a track.

    Attributes
    ----------
    states : (F, 16) estimates [x, v, p] (NaN where unknown)
    spread : (F, 16) posterior standard deviation (apf), NaN for the optimizer
    energy : (F,) objective at the estimate (the search's, before the limbs' polish)
    status : list of str, ``ok``, ``coast``, ``lost``, ``reinit`` or ``no_silhouette``
    seconds : (F,) wall time per frame
    joints : (F, 15, 2) joint positions of the estimates
    settings : dict
    labels : dict
        What the tracker changed in the labels, for ``run.json``: ``relabelled``,
        limb group (``legs``, ``arms``) -> frames whose left/right labels the
        track-level decision exchanged (their ``ok`` status becomes ``relabel``);
        ``start_repairs``, the limbs of the start poses that were repaired;
        ``rewound``, the frames of an incomplete start tracked again backward.
    filled_frames : list of int
        Frames whose E_lik saw the prediction in unobservable pixels (:func:`fill_unobservable`).
    """

    states: np.ndarray
    spread: np.ndarray
    energy: np.ndarray
    status: list[str]
    seconds: np.ndarray
    joints: np.ndarray
    settings: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)
    filled_frames: list[int] = field(default_factory=list)   # frames whose unobservable pixels were filled

    def to_table(self, fps: float) -> PoseTable:
        """The track as a :class:`~pftrack.posesio.PoseTable` (for ``poses.csv``)."""
        n = len(self.states)
        return PoseTable(frame=np.arange(n), time_s=np.arange(n) / float(fps),
                         angles=self.states[:, :N_BONES], joints=self.joints,
                         spread=self.spread, energy=self.energy, status=list(self.status))


class _HeldMasks:
    """Frames kept bit-packed for the passes of the restarts (one bit per pixel, not one byte).

    ``n``: hold at most this many (the unobservable pixels of ``n`` held masks); a None frame stays None.
    """

    def __init__(self, masks: Iterable[np.ndarray | None], n: int | None = None):
        self._frames = [_pack(m) for m in (masks if n is None else itertools.islice(masks, n))]

    def __len__(self) -> int:
        return len(self._frames)

    def __iter__(self):
        return map(_unpack, self._frames)


def _pack(mask: np.ndarray | None):
    """(bits, shape) of a mask's non-zero pixels, or None."""
    if mask is None:
        return None
    m = np.asarray(mask)
    return np.packbits(m != 0), m.shape


def _unpack(packed) -> np.ndarray | None:
    """The 0/1 uint8 mask of :func:`_pack`'s (bits, shape), or None."""
    if packed is None:
        return None
    bits, shape = packed
    return np.unpackbits(bits, count=int(np.prod(shape))).reshape(shape)


def center_of_mass(mask: np.ndarray) -> np.ndarray | None:
    """(x, y) centroid of a mask's foreground, or None when empty."""
    m = np.asarray(mask)
    if m.ndim != 2:
        ys, xs = np.nonzero(mask)
        return np.array([xs.mean(), ys.mean()]) if len(xs) else None
    return _centroid_from_counts(*mask_counts(m))


def _centroid_from_counts(row_counts: np.ndarray, col_counts: np.ndarray) -> np.ndarray | None:
    # The coordinate sums from the per-column and per-row counts, not from the list of every pixel:
    # integers well below 2**53, so they are exact, as the float sums of np.nonzero's coordinates
    # are, and the means are the same correctly rounded quotients.
    n = int(row_counts.sum())
    if n == 0:
        return None
    sx = int(col_counts @ np.arange(len(col_counts), dtype=np.int64))
    sy = int(row_counts @ np.arange(len(row_counts), dtype=np.int64))
    return np.array([np.float64(sx) / n, np.float64(sy) / n])


class Tracker:
    """Tracks a silhouette sequence with the paper's local models.

    Parameters
    ----------
    db : MotionDatabase
        Training database (must not hold the tracked motion for an honest test).
    body : body model
        ``pftrack.body`` model in the frame's pixel scale (``.lengths``, ``.pose``, ``.joints``).
    settings : TrackerSettings
    seed : int
        Seed of the ``numpy.random.Generator`` of the particle search.
    scorer_factory : callable, optional
        (frame mask, body) -> callable (P, 16) -> (P,) E_lik; default
        ``pftrack.body.score.PoseScorer(mask, body).score``.
    global_model : ARModel, optional
        The global AR(2) (GD); fitted from ``db`` when needed and not given.
    """

    def __init__(self, db: MotionDatabase, body, settings: TrackerSettings | None = None,
                 seed: int = 0, scorer_factory: Callable | None = None,
                 global_model: ARModel | None = None):
        self.db = db
        self.body = body
        self.settings = settings or TrackerSettings()
        if self.settings.weights is None:
            self.settings = replace(self.settings, weights=default_weights(getattr(body, "kind", "deformable")))
        if self.settings.couple_arms is None:
            self.settings = replace(self.settings, couple_arms=getattr(body, "kind", "deformable") != "cardboard")
        if self.settings.polish is None:
            self.settings = replace(self.settings, polish=tuple(LIMBS) if own_body(body) else ())
        self.seed = int(seed)
        self.index = RetrievalIndex.build(db)
        if scorer_factory is None:
            from ..body.score import PoseScorer

            def scorer_factory(mask, model):
                return PoseScorer(mask, model).score
        self.scorer_factory = scorer_factory
        self._starts = np.array([s.start for s in db.sequences], np.int64)[db.seq]
        self._lens = np.array([s.n_frames for s in db.sequences], np.int64)[db.seq]
        self._db_angles = db.angles.astype(np.float64)
        motion_id = {m: i for i, m in enumerate(db.motions)}
        seq_motion = np.array([motion_id[q.motion] for q in db.sequences], np.int64)
        pose_key = seq_motion[db.seq] * (int(db.frame.max()) + 1) + db.frame
        self._pose_group = np.unique(pose_key, return_inverse=True)[1].astype(np.int64).ravel()
        self._n_pose_groups = int(self._pose_group.max()) + 1 if len(db) else 0
        if self.settings.dynamics == "global":
            self.global_model = global_model or fit_global_ar2(db, noise_min_std=dynamics_floor(self.settings))
        else:
            self.global_model = global_model
        # Body size for the root proposal: 2.2 x leg length (thigh + shin), about the stature;
        # kept from the lengths so that any body model (with or without height_px) gives it.
        self._height = float(np.asarray(body.lengths)[[2, 3]].sum() * 2.2)
        # Floor of the partitioned search's diffusion: 0.3 deg, 0.1 % of the stature (about a pixel's tenth).
        self._prior_floor = _prior_floor(self.settings)
        self._diffusion_floor = np.r_[np.full(N_BONES, 0.3), np.full(N_DOF - N_BONES, 0.001 * self._height)]
        self._backward_tracker: Tracker | None = None

    # -- the local models ------------------------------------------------------------------

    def _region(self, cache: FrameDistanceCache, t: int, prediction) -> np.ndarray:
        d = cache.query(t, prediction, alpha=self.settings.alpha)
        return self._nearest(d)

    def _nearest(self, d: np.ndarray) -> np.ndarray:
        n = self.settings.region_size
        if not self.settings.distinct_region:
            return nearest(d, n)
        # The body shapes of one motion frame share its angles: take the best of each,
        # so the region holds n distinct poses rather than a few poses n/15 times over.
        return nearest_distinct(d, self._pose_group, n, self._n_pose_groups)

    def _prior(self, rows: np.ndarray):
        return fit_static_prior(self._db_angles[rows, :N_JOINT_ANGLES], min_std=self._prior_floor)

    def _fit_dynamics(self, rows: np.ndarray) -> ARModel:
        if self.settings.dynamics == "global":
            return self.global_model
        # One gathered array when every clip is whole (the same bits as the list of views).
        clips = region_clip_array(self._db_angles, self._starts, self._lens, rows)
        if clips is None:
            clips = region_clips(self._db_angles, self._starts, self._lens, rows)
        return fit_ar2(clips, noise_min_std=dynamics_floor(self.settings))

    def _proposal_cov(self, model: ARModel | None) -> np.ndarray:
        s = self.settings
        std = np.empty(N_DOF)
        if model is not None:
            std[:N_JOINT_ANGLES] = np.sqrt(np.diag(model.noise.cov)) * s.proposal_inflation
        else:
            std[:N_JOINT_ANGLES] = 4.0
        std[:N_JOINT_ANGLES] = np.maximum(std[:N_JOINT_ANGLES], s.min_angle_std)
        std[N_JOINT_ANGLES:N_BONES] = s.virtual_std
        std[N_BONES:] = s.root_std_frac * self._height
        cov = np.diag(std ** 2)
        if model is not None:
            # Keep the dynamics' correlations among the joint angles.
            q = model.noise.cov
            d = np.sqrt(np.diag(q))
            corr = q / np.outer(d, d)
            cov[:N_JOINT_ANGLES, :N_JOINT_ANGLES] = corr * np.outer(std[:N_JOINT_ANGLES], std[:N_JOINT_ANGLES])
        return cov

    def partitioned(self, objective, x0: np.ndarray, cov: np.ndarray, rng: np.random.Generator,
                    record: list | None = None):
        """The partitioned search of one frame with this tracker's settings (``record``: its layers)."""
        s = self.settings
        return partitioned_search(objective, x0, cov, rng, n_particles=s.particles,
                                  stage_layers=s.stage_layers, stages=s.stages,
                                  ess_fraction=s.ess_fraction, shrink=s.diffusion_shrink,
                                  min_std=self._diffusion_floor, extra=x0[None],
                                  refine_sweeps=s.refine_sweeps, coarse_layers=s.coarse_layers,
                                  refine_momentum=s.refine_momentum,
                                  refine_coarse_sweeps=s.refine_coarse_sweeps, refine_step=s.refine_step,
                                  refine_success_factor=s.refine_success_factor,
                                  refine_anchor=s.refine_anchor, refine_start=s.refine_start,
                                  record=record)

    def _search(self, objective: Objective, x0: np.ndarray, model: ARModel | None,
                rng: np.random.Generator):
        """(state, energy, spread, degenerate) of one frame's MAP search."""
        s = self.settings
        cov = self._proposal_cov(model)
        step = np.sqrt(np.diag(cov))
        if s.method == "apf":
            if s.search == "partitioned":
                r = self.partitioned(objective, x0, cov, rng)
            else:
                r = annealed_search(objective, x0, cov, rng, n_particles=s.particles, n_layers=s.layers,
                                    ess_fraction=s.ess_fraction, shrink=s.diffusion_shrink, extra=x0[None])
            state, energy = r.state, r.energy
            if s.refine_evals > 0 and np.isfinite(energy):
                # The particles find the basin; a short local search reaches its floor, which the best
                # of a finite sample in 16 dimensions does not (docs/results.md).
                polished = optimize_map(objective, state, step, max_evals=s.refine_evals)
                state, energy = polished.state, polished.energy
            spread = calibrate_spread(r.std, s.spread_calibration)
            return state, energy, spread, bool(r.degenerate or not np.isfinite(energy))
        r = optimize_map(objective, x0, step, max_evals=s.max_evals)
        return r.state, r.energy, np.full(N_DOF, np.nan), not np.isfinite(r.energy)

    # -- the frame loop --------------------------------------------------------------------

    def track(self, masks: Iterable[np.ndarray], init_states: Sequence[np.ndarray],
              progress: Callable[[int], None] | None = None,
              inspect: Callable | None = None,
              unobservable: Iterable[np.ndarray | None] | None = None) -> TrackResult:
        """Track a sequence of binary silhouettes, starting from the poses of its first two frames.

        With ``settings.restarts`` K > 1 the frames are held (bit-packed) and tracked K times with the
        seeds ``seed``, ``seed + 1``, ...; the result is their per-frame mean (:mod:`pftrack.track.restarts`),
        with the statuses and labels of the track of lowest total energy, and K passes' seconds per frame.

        Parameters
        ----------
        masks : iterable of (H, W) arrays
            Frames' silhouettes (non-zero = person); streamed, not all held.
        init_states : (2, 16) array_like
            States [x, v, p] of frames 0 and 1 (e.g. from ``truth.csv``), in frame pixels.
        progress : callable, optional
            Called with the index of each finished frame.
        inspect : callable, optional
            Called as ``inspect(t, objective, x0, estimate)`` after each searched frame
            (for diagnostics and the weight tuning).
        unobservable : iterable of (H, W) arrays or None, optional
            Per frame, in step with ``masks`` (each read after its mask), the pixels outside the
            silhouette that could not have shown the person (``io.silhouettes.BackgroundSegmenter.observe``;
            None for a frame without them). With ``settings.fill_unobservable`` E_lik sees the body
            posed at the frame's start there (:func:`fill_unobservable`).
        """
        init = np.asarray(init_states, float)
        if init.shape != (2, N_DOF) or not np.isfinite(init).all():
            raise PftrackError("tracking starts from the finite 16-DOF states of the first two frames")
        if not self.settings.fill_unobservable:
            unobservable = None
        if self.settings.restarts == 1:
            return self._track_once(masks, init, self.seed, progress, inspect, unobservable)
        return self._track_restarts(masks, init, progress, inspect, unobservable)

    def _track_restarts(self, masks, init, progress, inspect, unobservable=None) -> TrackResult:
        """``settings.restarts`` tracks (seeds ``seed``, ``seed + 1``, ...) combined by :func:`combine_tracks`."""
        k = self.settings.restarts
        held = _HeldMasks(masks)             # every pass reads the frames again
        held_u = _HeldMasks(unobservable, len(held)) if unobservable is not None else None
        n = len(held)
        runs = []
        for r in range(k):
            # The bar advances over the K passes together: frame t of pass r is (r n + t + 1) / K frames done.
            step = (lambda t, r=r: progress((r * n + t + 1) // k - 1)) if progress else None
            runs.append(self._track_once(held, init, self.seed + r, step, inspect if r == 0 else None, held_u))
        c = combine_tracks([x.states for x in runs], [x.spread for x in runs], [x.energy for x in runs])
        ref = runs[c.reference]
        joints = np.full((n, 15, 2), np.nan)
        good = np.isfinite(c.states).all(axis=1)
        if good.any():
            joints[good] = self.body.joints(c.states[good])
        labels = dict(ref.labels) | {"restarts": {"seeds": [self.seed + r for r in range(k)],
                                                  "reference_seed": self.seed + c.reference,
                                                  "frames_aligned": c.exchanged}}
        return TrackResult(c.states, c.spread, c.energy, list(ref.status), np.sum([x.seconds for x in runs], axis=0),
                           joints, settings=dict(ref.settings) | {"seed": self.seed}, labels=labels,
                           filled_frames=ref.filled_frames)

    def _track_once(self, masks, init: np.ndarray, seed: int, progress, inspect, unobservable=None) -> TrackResult:
        """One track of the sequence with the generator seeded by ``seed`` (see :meth:`track`)."""
        s = self.settings
        rng = np.random.default_rng(seed)
        cache = FrameDistanceCache(self.index)
        states, spreads, energies, status, seconds = [], [], [], [], []
        last: list[int] = []              # the two latest frames with an estimate
        prev_mask_com = None
        model_next: ARModel | None = None
        prediction = None
        ok_energies: deque[float] = deque(maxlen=s.lost_window)    # E_lik of the latest good frames
        repairs: list[dict] = []
        sizes: deque[tuple[float, float]] = deque(maxlen=s.lost_window)   # of good frames: mask_size
        n_coast = 0                       # frames coasted in a row
        run_incomplete = False            # ... and whether an incomplete silhouette began or joined the run
        # The first seconds' frames, bit-packed, and their sizes, for rewinding an incomplete start.
        hold = int(round(REWIND_HOLD_S * float(self.db.fps))) if s.rewind > 0 else 0
        head: list[tuple[np.ndarray, tuple]] = []
        head_unobservable: list[tuple[np.ndarray, tuple] | None] = []
        head_sizes: list[tuple[float, float]] = []
        unobservable = iter(unobservable) if unobservable is not None else None
        filled: list[int] = []
        # Per polished group: its bones and frame -> (2, 2) limb offsets (track.polish).
        polish = {g: (limb_bones(g), {}) for g in s.polish}
        for t, mask in enumerate(masks):
            t0 = time.perf_counter()
            mask = np.asarray(mask)
            hidden = next(unobservable, None) if unobservable is not None else None
            if t < hold:
                head.append(_pack(mask))
                head_unobservable.append(_pack(hidden))
                head_sizes.append((np.nan, np.nan))
            # One pass over the mask for its centroid, feature and size (pftrack._mask_kernels).
            counts = mask_counts(mask) if mask.ndim == 2 else None
            com = _centroid_from_counts(*counts) if counts is not None else center_of_mass(mask)
            if com is None:
                states.append(np.full(N_DOF, np.nan)); spreads.append(np.full(N_DOF, np.nan))
                energies.append(np.nan); status.append("no_silhouette")
                seconds.append(time.perf_counter() - t0)
                if progress:
                    progress(t)
                continue
            cache.set_feature(t, silhouette_feature(mask) if counts is None else feature_from_counts(*counts))
            if t >= 2 and len(last) < 2:
                raise PftrackError("frames 0 and 1 must show the person: tracking starts from their poses")
            if t < 2:
                x = init[t].copy()
                lik = self.scorer_factory(mask, self.body)
                if s.repair_start:                                                        # robust start
                    region = self._db_angles[self._nearest(cache.query(t, None)), :N_BONES]
                    x, reps = repair_start_pose(x, lik, region, frame=t)
                    repairs.extend(r.record() for r in reps)
                e_lik = float(np.asarray(lik(x[None]))[0])
                states.append(x); spreads.append(np.zeros(N_DOF)); energies.append(np.nan)
                status.append("ok")
                for _, offsets in polish.values():      # the start poses are the user's: kept as given
                    offsets[t] = np.zeros((2, 2))
                rows = self._region(cache, t, x[:N_BONES])
                model_next = self._fit_dynamics(rows) if t == 1 else None
                cache.set_pose(t, x[:N_BONES])
                ok_energies.append(e_lik)
                sizes.append(mask_size(mask, self.body, x, counts))
                if t < hold:
                    head_sizes[t] = sizes[-1]
            else:
                x1, x2 = states[last[-1]], states[last[-2]]
                prediction = (model_next.predict(x1[:N_JOINT_ANGLES], x2[:N_JOINT_ANGLES])
                              if model_next is not None else x1[:N_JOINT_ANGLES])
                query = np.concatenate([prediction, x1[N_JOINT_ANGLES:N_BONES]])
                rows = self._region(cache, t, query)                                      # Step 1
                prior = self._prior(rows)                                                 # Step 2
                model_t, model_next = model_next, self._fit_dynamics(rows)                # Step 3
                x0 = np.empty(N_DOF)                                                      # Step 4
                x0[:N_JOINT_ANGLES] = prediction
                x0[N_JOINT_ANGLES:N_BONES] = x1[N_JOINT_ANGLES:N_BONES]
                x0[N_BONES:] = x1[N_BONES:] + (com - prev_mask_com if prev_mask_com is not None else 0.0)
                seen = fill_unobservable(mask, hidden, self.body, x0)
                if seen is not mask:
                    filled.append(t)
                lik = self.scorer_factory(seen, self.body)
                obj = Objective(lik, prior, model_t, x1[:N_JOINT_ANGLES], x2[:N_JOINT_ANGLES], s.weights,
                                robust_k=s.robust_k or None)
                x, e, spread, degenerate = self._search(obj, x0, model_t, rng)
                if inspect is not None:
                    inspect(t, obj, x0, x)
                st = "ok"
                level = _median(ok_energies) if ok_energies else np.inf
                e_lik = float(obj.terms(x[None])[0][0])
                size = mask_size(mask, self.body, x0, counts)
                if t < hold:
                    head_sizes[t] = size
                bad = degenerate or (len(ok_energies) >= 3 and e_lik > max(s.lost_factor * level, s.lost_min))
                short = _incomplete(size, sizes, s.coast_area, s.coast_height)
                # A person coming out of clutter is still damaged after the silhouette is whole enough
                # to pass as complete: the run keeps the longer budget it began with.
                run_incomplete = run_incomplete or short
                budget = max(s.coast_frames, s.coast_incomplete_frames) if run_incomplete else s.coast_frames
                if (bad or short) and n_coast < budget:                                  # coast
                    x_c, _, spread_c, degenerate_c = self._coast(lik, prior, model_t, x1, x2, x0, rng)
                    if not degenerate_c:
                        x, spread, st, n_coast = x_c, spread_c, "coast", n_coast + 1
                        e = float(np.asarray(obj(x[None]))[0])
                if bad and st != "coast":
                    st = "lost"
                    x_re, e_re, spread_re, degenerate_re = self._reinit(cache, t, x1, x0, lik, rng)
                    if s.reinit_labels:
                        x_re, spread_re = _continuous_labels(obj, x_re, spread_re)
                    if not degenerate_re and e_re < e:
                        x, e, spread, st = x_re, e_re, spread_re, "reinit"
                        e_lik = float(np.asarray(lik(x[None]))[0])
                        model_next = self._fit_dynamics(self._region(cache, t, x[:N_BONES]))
                if st in ("ok", "reinit"):
                    ok_energies.append(e_lik)
                if st == "reinit" or not (bad or short):
                    n_coast, run_incomplete = 0, False
                if st == "ok" and not short:
                    sizes.append(size)
                states.append(x); spreads.append(spread); energies.append(e); status.append(st)
                cache.set_pose(t, x[:N_BONES])                                            # Step 5 next loop
                if st == "ok":
                    self._polish_frame(polish, lik, x, t)
            # A re-initialised pose does not continue the frames before it: the next frame's
            # prediction (and E_dyn) start from it at rest, not from the jump onto it.
            last = [t, t] if status[-1] == "reinit" else last[-1:] + [t]
            prev_mask_com = com
            seconds.append(time.perf_counter() - t0)
            if progress:
                progress(t)
        if not states:
            raise PftrackError("no frames to track")
        rewound = (self._rewind(head, head_unobservable, head_sizes, states, spreads, energies, status, seconds, seed)
                   if head else [])
        S, spread = np.array(states), np.array(spreads)
        relabelled = {}
        if s.relabel:
            S, spread, relabelled = _consistent_track(S, spread, status, float(self.db.fps), s.couple_arms)
        for group, (_, offsets) in polish.items():
            for t in rewound:           # tracked again backward: the offsets were of the forward estimate
                offsets.pop(t, None)
            S = polish_track(S, offsets, group, exchanged=relabelled.get(group, ()))
        joints = np.full((len(S), 15, 2), np.nan)
        good = np.isfinite(S).all(axis=1)
        if good.any():
            joints[good] = self.body.joints(S[good])
        return TrackResult(S, spread, np.array(energies), status, np.array(seconds),
                           joints, settings=asdict(s) | {"seed": seed},
                           labels={"relabelled": relabelled, "start_repairs": repairs, "rewound": rewound},
                           filled_frames=filled)

    def _polish_frame(self, polish: dict, lik, x: np.ndarray, t: int) -> None:
        """Each polished group's limb offsets at frame ``t`` (:func:`.polish.limb_offsets`), kept for the end."""
        for group, (bones, offsets) in polish.items():
            offsets[t] = limb_offsets(lik, x, bones, LIMB_RANGES[group], self.settings.weights[0],
                                      self.settings.polish_shrink_sd)

    def _rewind(self, head, head_unobservable, head_sizes, states, spreads, energies, status, seconds,
                seed) -> list[int]:
        """Track an incomplete start again backward (:mod:`.rewind`), in place; the frames replaced."""
        s = self.settings
        k = incomplete_start(head_sizes, s.coast_area, s.coast_height)
        end = k + s.rewind
        if k == 0 or end >= len(head) or status[end] != "ok" or status[end - 1] != "ok":
            return []
        back = self._backward()._track_once(map(_unpack, head[end::-1]), np.stack([states[end], states[end - 1]]),
                                            seed, None, None, map(_unpack, head_unobservable[end::-1]))
        for t in range(end - 1):
            seconds[t] += back.seconds[end - t]
        return splice_backward({"states": states, "spreads": spreads, "energies": energies, "status": status},
                               {"states": back.states, "spreads": back.spread, "energies": back.energy,
                                "status": back.status}, end)

    def _backward(self) -> "Tracker":
        """This tracker over the database played backward, for :meth:`_rewind` (built once)."""
        if self._backward_tracker is None:
            settings = replace(self.settings, rewind=0, relabel=False, restarts=1, repair_start=False, polish=())
            self._backward_tracker = Tracker(self.db.time_reversed(), self.body, settings, seed=self.seed,
                                             scorer_factory=self.scorer_factory)
        return self._backward_tracker

    def _coast(self, lik, prior, model, x1, x2, x0, rng):
        """Search a frame whose silhouette is not trusted: the static prior and the dynamics weighted
        up by ``coast_gain`` (Gaussian, not Huber), so the pose follows the motion through it."""
        s = self.settings
        a, b, c = s.weights
        obj = Objective(lik, prior, model, x1[:N_JOINT_ANGLES], x2[:N_JOINT_ANGLES],
                        (a, b * s.coast_gain, c * s.coast_gain), robust_k=None)
        return self._search(obj, x0, model, rng)

    def _reinit(self, cache, t, x1, x0, lik, rng):
        """Re-initialise from the best silhouette-chunk match, searching with the static prior only."""
        s = self.settings
        rows = self._nearest(cache.query(t, None))
        prior = self._prior(rows)
        start = x0.copy()
        start[:N_BONES] = self._db_angles[rows[0], :N_BONES]
        obj = Objective(lik, prior, None, x1[:N_JOINT_ANGLES], x1[:N_JOINT_ANGLES], s.weights,
                        robust_k=s.robust_k or None)
        return self._search(obj, start, None, rng)


# Body sources whose outline is the person's, part by part (pftrack body build --from-render, the
# experiments' bodies, build_from_part_masks): the limbs' polish trusts E_lik only with them.
OWN_BODY_SOURCES = ("render", "part_masks")


def own_body(body) -> bool:
    """Whether ``body`` is a deformable model built for the person tracked from their parts' masks.

    Not the default body (``pftrack track`` without ``--body`` fits it to the silhouette) nor a body built
    from one annotated silhouette, whose overlapping parts it cannot separate: with both the limbs' polish
    (``TrackerSettings.polish`` None) made the tracks worse (docs/gait_analysis.md, "The limbs' finishing pass").
    """
    source = getattr(body, "source", None) or {}
    return getattr(body, "kind", "deformable") == "deformable" and source.get("type") in OWN_BODY_SOURCES


def fill_unobservable(mask: np.ndarray, unobservable: np.ndarray | None, body, state: np.ndarray) -> np.ndarray:
    """The silhouette E_lik sees: ``mask`` with the unobservable pixels that the body posed at ``state`` covers.

    A pixel the segmentation could not have seen the person in (the background there has a colour
    the person wears) is no evidence that the person is not there; counted as background, it pushes
    a limb crossing a patch of its colour out of it (a cluttered scene's arms stopped swinging over a
    rectangle of the shirt's colour). Filled with the body posed at the frame's start (the prediction),
    it leaves those parts to the priors and the dynamics, as coasting does for the whole frame.

    Returns ``mask`` itself when nothing is filled (``unobservable`` None, the pose invalid, or no
    unobservable pixel under it), else a copy with those pixels set to 1.
    """
    from ..body.score import polygons
    from ..likelihood import rasterize

    if unobservable is None:
        return mask
    polys = polygons(body, np.asarray(state, float)[None])[0]
    if not np.isfinite(polys).all():
        return mask
    add = (rasterize(polys, mask.shape) != 0) & (np.asarray(unobservable) != 0) & (np.asarray(mask) == 0)
    if not add.any():
        return mask
    out = np.array(mask, copy=True)
    out[add] = 1
    return out


def mask_size(mask: np.ndarray, body, state: np.ndarray, counts=None) -> tuple[float, float]:
    """The silhouette's area and height over those of the body model posed at ``state`` (the prediction).

    Against the model rather than in pixels, so that the legs' overlap over the gait cycle, which
    changes a side view's area by 15 %, changes both alike and leaves the ratio to a lost limb.
    ``counts``: the mask's (row, column) foreground counts if already known.
    """
    from ..body.score import polygons
    from ..likelihood import rasterize

    polys = polygons(body, state[None])[0]
    if not np.isfinite(polys).all():
        return np.nan, np.nan
    model_rows, _ = mask_counts(rasterize(polys, mask.shape))
    rows = (counts if counts is not None else mask_counts(mask))[0]
    r, mr = np.flatnonzero(rows), np.flatnonzero(model_rows)
    if not r.size or not mr.size:
        return np.nan, np.nan
    return (float(rows.sum()) / float(model_rows.sum()),
            float(r[-1] - r[0] + 1) / float(mr[-1] - mr[0] + 1))


def _incomplete(size: tuple[float, float], sizes, area_frac: float, height_frac: float) -> bool:
    """Whether a silhouette is far smaller than the running level of the good frames (3 at least)."""
    if len(sizes) < 3 or not np.isfinite(size).all():
        return False
    area, height = _nanmedian_columns(sizes)
    return size[0] < area_frac * area or size[1] < height_frac * height


def _middle(v: list) -> float:
    """The median of sorted finite floats as NumPy takes it: the middle one, or ``(low + high) / 2``."""
    h = len(v) // 2
    return float(v[h]) if len(v) % 2 else (float(v[h - 1]) + float(v[h])) / 2.0


def _median(values) -> float:
    """``np.median(values)`` of a few floats (the running energy level), by sorting: the same
    bits without its partition and NaN checks."""
    v = sorted(float(x) for x in values)
    if not np.isfinite(v).all():
        return float(np.median(np.asarray(values, float)))
    return _middle(v)


def _nanmedian_columns(rows) -> tuple[float, ...]:
    """``np.nanmedian(np.asarray(rows), axis=0)`` of a few rows of floats, as a tuple.

    For finite rows (the usual case) each column's middle values by sorting, their mean
    taken as np.nanmedian takes it (``(low + high) / 2``; a single middle value is itself),
    so the same bits at a hundredth of the cost of its masked-array path.
    """
    cols = [sorted(c) for c in zip(*rows)]
    if not all(np.isfinite(v).all() for v in cols):
        return tuple(np.nanmedian(np.asarray(rows, float), axis=0))
    return tuple(_middle(v) for v in cols)


def _continuous_labels(obj: Objective, x: np.ndarray, spread: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The labelling of a re-initialised pose that continues the track's motion.

    The silhouette chunk cannot tell left from right, so each of the four labellings
    (legs, arms exchanged or not) is scored by the frame's full objective, whose
    dynamics term measures how each limb moved into the frame from the last estimates.
    """
    variants = label_variants(x)
    k = int(np.argmin(obj(variants)))
    legs, arms = bool(k // 2), bool(k % 2)
    return variants[k], relabel(spread, legs=legs, arms=arms)


def _consistent_track(S: np.ndarray, spread: np.ndarray, status: list[str], fps: float, couple_arms: bool):
    """Apply the track-level labelling decision (legs and arms together, or the legs alone);
    statuses say where."""
    if couple_arms:
        flips = dict(zip(("legs", "arms"), joint_labels(S, fps=fps)))
    else:
        flips = {"legs": consistent_labels(S, "legs", fps=fps)}
    relabelled = {}
    for group, flip in flips.items():
        if flip.any():
            S[flip] = relabel(S[flip], **{group: True})
            spread[flip] = relabel(spread[flip], **{group: True})
            for t in np.flatnonzero(flip):
                if status[t] == "ok":
                    status[t] = "relabel"
        relabelled[group] = [int(t) for t in np.flatnonzero(flip)]
    return S, spread, relabelled
