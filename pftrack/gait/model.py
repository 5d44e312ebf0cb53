"""The generative gait model: its parameters, evaluation and JSON file format.

Every channel c (18 side-view angles in degrees, two root channels in cm) is a
Fourier series over the gait phase phi in [0, 1)::

    y_c(phi) = a_c0 + sum_k a_ck cos(2 pi k phi) + b_ck sin(2 pi k phi),  k = 1..K

The coefficient vector theta of a walk at speed s is::

    theta = mean + speed_slope * (s - speed_ref) + sum_j z_j components_j

(``components`` are principal directions already scaled by their standard
deviation). The style scores z are drawn from a kernel density over the
fitted trials' own scores (``trial_scores``), so samples stay near real
gaits instead of extrapolating a Gaussian across the gap between subjects.
See ``docs/gait_model.md``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import PftrackError
from ..fileio import read_json, write_text_atomic
from ..motion3d import SEGMENTS
from ..pose import BONES

FORMAT = "pftrack-gait-model"
FORMAT_VERSION = 1

# The 14 pose bones, then the 2D angles the renderer also needs (ankle->toe,
# wrist->hand; down-resting convention of pose.py, so a horizontal foot
# pointing forward is +90), then the root: height above the floor and its
# forward surge about constant-speed motion, both in cm so that their
# coefficients round like the angles' and weigh comparably in the PCA.
EXTRA_ANGLES: tuple[str, ...] = ("l_foot", "r_foot", "l_hand", "r_hand")
ROOT_CHANNELS: tuple[str, ...] = ("root_height_cm", "root_surge_cm")
CHANNELS: tuple[str, ...] = BONES + EXTRA_ANGLES + ROOT_CHANNELS
N_ANGLE_CHANNELS = len(BONES) + len(EXTRA_ANGLES)
_SCALARS = ("speed_ref", "speed_mean", "speed_std", "cadence_intercept", "cadence_slope", "cadence_std",
            "bandwidth", "noise_tau_s", "hip_half_width", "shoulder_half_width")


def fourier_basis(phase, n_harmonics: int) -> np.ndarray:
    """(N, 2K+1) design matrix [1, cos 2pi phi, sin 2pi phi, ..., cos 2pi K phi, sin 2pi K phi]."""
    p = 2.0 * np.pi * np.asarray(phase, dtype=float)[:, None]
    k = np.arange(1, n_harmonics + 1)[None, :]
    out = np.empty((p.shape[0], 2 * n_harmonics + 1))
    out[:, 0] = 1.0
    out[:, 1::2] = np.cos(k * p)
    out[:, 2::2] = np.sin(k * p)
    return out


@dataclass
class GaitModel:
    """Parameters of the generative gait model.

    Attributes
    ----------
    n_harmonics : int
        K, harmonics per channel.
    channels : tuple of str
        Channel names (``CHANNELS``).
    mean, speed_slope : (C, 2K+1) float arrays
        Mean coefficients at ``speed_ref`` and their change per m/s.
    components : (R, C, 2K+1) float array
        Principal directions of the across-trial variation, each scaled by its
        standard deviation.
    speed_ref : float
        Speed (m/s) at which ``mean`` applies (the trials' mean speed).
    speed_mean, speed_std : float
        Normal distribution of walking speed (m/s), clipped to ``speed_range``.
    speed_range : (2,) float array
    cadence_intercept, cadence_slope, cadence_std : float
        cadence = intercept + slope * speed + N(0, std^2), cycles per second.
    cadence_range : (2,) float array
        Sampled cadences are clipped to this range.
    trial_scores : (N, R) float array
        PC scores of the fitted trials (units of component std).
    cadence_residuals : (N,) float array
        The trials' cadence minus the speed law (cycles/s), drawn together
        with their scores so a style keeps its stride length.
    bandwidth : float
        Kernel width around each trial's scores (component stds; for the
        cadence, units of ``cadence_std``).
    noise_std : (C,) float array
        Per-frame noise (channel units): stationary std of an AR(1) process.
    noise_tau_s : float
        Its correlation time in seconds (so the noise is fps-independent).
    segment_lengths : (18,) float array
        3D segment lengths in metres, ``pftrack.motion3d.SEGMENTS`` order.
    bone_lengths_2d : (14,) float array
        Side-view bone lengths in metres (the 2D model's), ``BONES`` order.
    hip_half_width, shoulder_half_width : float
        Lateral distance (m) of each hip / shoulder joint from the mid-plane.
    meta : dict
        Provenance and fit diagnostics (trials, held-out errors, variance explained).
    """

    n_harmonics: int
    channels: tuple[str, ...]
    mean: np.ndarray
    speed_slope: np.ndarray
    components: np.ndarray
    speed_ref: float
    speed_mean: float
    speed_std: float
    speed_range: np.ndarray
    cadence_intercept: float
    cadence_slope: float
    cadence_std: float
    cadence_range: np.ndarray
    trial_scores: np.ndarray
    cadence_residuals: np.ndarray
    bandwidth: float
    noise_std: np.ndarray
    noise_tau_s: float
    segment_lengths: np.ndarray
    bone_lengths_2d: np.ndarray
    hip_half_width: float
    shoulder_half_width: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.channels = tuple(self.channels)
        C, n = len(self.channels), 2 * int(self.n_harmonics) + 1
        self.mean = _arr(self.mean, (C, n), "mean")
        self.speed_slope = _arr(self.speed_slope, (C, n), "speed_slope")
        comps = np.asarray(self.components, dtype=float)
        if comps.size == 0:
            comps = comps.reshape(0, C, n)
        if comps.ndim != 3:
            raise PftrackError(f"gait model field 'components' has shape {comps.shape}, expected (R, {C}, {n})")
        self.components = _arr(comps, (comps.shape[0], C, n), "components")
        self.speed_range = _arr(self.speed_range, (2,), "speed_range")
        self.cadence_range = _arr(self.cadence_range, (2,), "cadence_range")
        R = self.components.shape[0]
        scores = np.asarray(self.trial_scores, dtype=float).reshape(-1, R)
        self.trial_scores = _arr(scores, (scores.shape[0], R), "trial_scores")
        self.cadence_residuals = _arr(self.cadence_residuals, (scores.shape[0],),
                                      "cadence_residuals")
        if scores.shape[0] < 1:
            raise PftrackError("gait model has no trial scores to sample styles from")
        self.noise_std = _arr(self.noise_std, (C,), "noise_std")
        self.segment_lengths = _arr(self.segment_lengths, (len(SEGMENTS),), "segment_lengths")
        self.bone_lengths_2d = _arr(self.bone_lengths_2d, (len(BONES),), "bone_lengths_2d")
        for name in _SCALARS:
            if not np.isfinite(getattr(self, name)):
                raise PftrackError(f"gait model field '{name}' is not a finite number")
        if self.channels != CHANNELS:
            raise PftrackError(f"gait model channels {self.channels} differ from this version's "
                               f"{CHANNELS}; refit the model (pftrack gait fit --mocap DIR)")

    @property
    def n_components(self) -> int:
        return int(self.components.shape[0])

    def coefficients(self, speed: float, z=None) -> np.ndarray:
        """(C, 2K+1) Fourier coefficients of a walk at ``speed`` with PC scores ``z``."""
        theta = self.mean + self.speed_slope * (float(speed) - self.speed_ref)
        if z is not None and self.n_components:
            theta = theta + np.tensordot(np.asarray(z, float), self.components, axes=1)
        return theta

    def evaluate(self, phase, speed: float, z=None) -> np.ndarray:
        """(N, C) channel values at the phases ``phase`` (no per-frame noise)."""
        theta = self.coefficients(speed, z)
        return fourier_basis(phase, self.n_harmonics) @ theta.T

    def cadence(self, speed: float) -> float:
        """Mean cadence (cycles/s) at ``speed``."""
        return float(self.cadence_intercept + self.cadence_slope * speed)

    # ---- serialisation -------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready dict with coefficients rounded to what the model resolves."""
        return {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "n_harmonics": int(self.n_harmonics),
            "channels": list(self.channels),
            "coefficient_layout": "a0, a1, b1, ..., aK, bK (cos, sin pairs)",
            "units": "angles deg, root channels cm, speed m/s, cadence cycles/s, lengths m",
            # 0.01 deg / 0.01 cm is far below the cycle-to-cycle variation of real gait.
            "mean": _round(self.mean, 2),
            "speed_slope": _round(self.speed_slope, 1),
            "components": _round(self.components, 1),
            "speed_ref": round(float(self.speed_ref), 4),
            "speed_mean": round(float(self.speed_mean), 4),
            "speed_std": round(float(self.speed_std), 4),
            "speed_range": _round(self.speed_range, 4),
            "cadence_intercept": round(float(self.cadence_intercept), 4),
            "cadence_slope": round(float(self.cadence_slope), 4),
            "cadence_std": round(float(self.cadence_std), 4),
            "cadence_range": _round(self.cadence_range, 4),
            "trial_scores": _round(self.trial_scores, 2),
            "cadence_residuals": _round(self.cadence_residuals, 4),
            "bandwidth": round(float(self.bandwidth), 4),
            "noise_std": _round(self.noise_std, 3),
            "noise_tau_s": round(float(self.noise_tau_s), 4),
            "segment_lengths": {s: round(float(v), 4) for s, v in
                                zip(SEGMENTS, self.segment_lengths)},
            "bone_lengths_2d": {b: round(float(v), 4) for b, v in
                                zip(BONES, self.bone_lengths_2d)},
            "hip_half_width": round(float(self.hip_half_width), 4),
            "shoulder_half_width": round(float(self.shoulder_half_width), 4),
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, d: dict, source: str = "gait model") -> "GaitModel":
        """Build a model from :meth:`to_dict` output; checks format and version."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise PftrackError(f"{source}: not a pftrack gait model (missing format "
                               f"'{FORMAT}')")
        if d.get("version") != FORMAT_VERSION:
            raise PftrackError(f"{source}: gait model format version {d.get('version')}, this "
                               f"pftrack reads version {FORMAT_VERSION}; refit with "
                               f"'pftrack gait fit --mocap DIR'")
        try:
            seg = d["segment_lengths"]
            bl = d["bone_lengths_2d"]
            return cls(
                n_harmonics=int(d["n_harmonics"]), channels=tuple(d["channels"]),
                mean=d["mean"], speed_slope=d["speed_slope"], components=d["components"],
                speed_ref=float(d["speed_ref"]), speed_mean=float(d["speed_mean"]),
                speed_std=float(d["speed_std"]), speed_range=d["speed_range"],
                cadence_intercept=float(d["cadence_intercept"]),
                cadence_slope=float(d["cadence_slope"]), cadence_std=float(d["cadence_std"]),
                cadence_range=d["cadence_range"], trial_scores=d["trial_scores"],
                cadence_residuals=d["cadence_residuals"], bandwidth=float(d["bandwidth"]),
                noise_std=d["noise_std"],
                noise_tau_s=float(d["noise_tau_s"]),
                segment_lengths=[seg[s] for s in SEGMENTS],
                bone_lengths_2d=[bl[b] for b in BONES],
                hip_half_width=float(d["hip_half_width"]),
                shoulder_half_width=float(d["shoulder_half_width"]),
                meta=dict(d.get("meta", {})))
        except (KeyError, TypeError, ValueError, OverflowError) as e:
            raise PftrackError(f"{source}: malformed gait model ({type(e).__name__}: {e}); "
                               f"refit with 'pftrack gait fit --mocap DIR'") from e
        except PftrackError as e:  # a field check of __post_init__: say which file
            raise PftrackError(f"{source}: {e}") from e

    def to_json(self) -> str:
        """Compact, still diffable JSON text: one line per innermost number list."""
        text = json.dumps(self.to_dict(), indent=1)
        # Collapse lists of plain numbers onto one line.
        return re.sub(r"\[\s*([-0-9.eE+,\s]+?)\s*\]",
                      lambda m: "[" + ",".join(x.strip() for x in m.group(1).split(",")) + "]",
                      text) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the model as JSON, atomically."""
        write_text_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> "GaitModel":
        """Read a model written by :meth:`save`.

        Raises
        ------
        PftrackError
            If the file is missing, not JSON, or not a gait model of this version.
        """
        path = Path(path)
        return cls.from_dict(read_json(path), source=str(path))


def _arr(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise PftrackError(f"gait model field '{name}' has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise PftrackError(f"gait model field '{name}' holds non-finite values")
    return a


def _round(a: np.ndarray, decimals: int):
    r = np.round(np.asarray(a, dtype=float), decimals) + 0.0  # + 0.0 turns -0.0 into 0.0
    return r.tolist()


def default_model_path():
    """The shipped model file (an ``importlib.resources`` Traversable)."""
    return resources.files("pftrack").joinpath("data/gait_model.json")


def load_default_gait_model() -> GaitModel:
    """The gait model shipped in the package (``pftrack/data/gait_model.json``).

    Raises
    ------
    PftrackError
        If the installation lacks the file (reinstall pftrack or refit with
        ``pftrack gait fit --mocap DIR``).
    """
    res = default_model_path()
    try:
        text = res.read_text(encoding="utf-8")
    except (OSError, FileNotFoundError) as e:
        raise PftrackError("the shipped gait model pftrack/data/gait_model.json is missing; "
                           "reinstall pftrack or refit with 'pftrack gait fit --mocap DIR'") from e
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise PftrackError(f"the shipped gait model is not valid JSON ({e})") from e
    return GaitModel.from_dict(d, source="pftrack/data/gait_model.json")
