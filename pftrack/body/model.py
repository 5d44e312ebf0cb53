"""Body models (deformable DM and cardboard CM): data classes and their JSON file format.

Both models are stored in the pixels of the frame they were built from
(``height_px`` is the person's silhouette height there) and posed by the
16-DOF state of :mod:`pftrack.pose` (14 angles in degrees + root x, y).

File format (``docs/body_models.md``)::

    {"format": "pftrack-body-model", "version": 1, "kind": "deformable" | "cardboard",
     "K": vertices per polygon, "height_px": float, "bones": [14 names], "lengths": [14],
     "parts": {part: {"bones": [b1, b2], "local": K x [[a1, p1], [a2, p2]], "weights": K}}  # deformable
     "trapezoids": {bone: 4 x [a, p]}                                                     # cardboard
     "source": {...}}

``local`` holds each vertex's (along, perpendicular) coordinates in the frame of
each of the part's two bones; ``weights`` the weight of the second bone.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParseError
from ..fileio import read_json, write_text_atomic
from ..pose import BONES, BONE_INDEX, N_BONES, N_JOINT_ANGLES, PARTS

FORMAT = "pftrack-body-model"
VERSION = 1
KINDS = ("deformable", "cardboard")
MAX_K = 10_000  # vertices per contour; far above any model, it bounds what a corrupt file can allocate

#: The three joints of each part's chain (first, middle, last) and its two bones.
PART_CHAINS: dict[str, tuple[str, str, str]] = {
    "torso": ("root", "neck", "head_top"),
    "l_leg": ("l_hip", "l_knee", "l_ankle"),
    "r_leg": ("r_hip", "r_knee", "r_ankle"),
    "l_arm": ("l_shoulder", "l_elbow", "l_wrist"),
    "r_arm": ("r_shoulder", "r_elbow", "r_wrist"),
}
PART_BONES: dict[str, tuple[str, str]] = {
    "torso": ("torso", "head"),
    "l_leg": ("l_thigh", "l_shin"),
    "r_leg": ("r_thigh", "r_shin"),
    "l_arm": ("l_upper_arm", "l_forearm"),
    "r_arm": ("r_upper_arm", "r_forearm"),
}
#: (5, 2) bone indices of the parts, in ``PARTS`` order.
PART_BONE_INDEX = np.array([[BONE_INDEX[b] for b in PART_BONES[p]] for p in PARTS], dtype=np.int64)
#: The ten real bones (the cardboard model's patches), in ``BONES`` order.
REAL_BONES: tuple[str, ...] = BONES[:N_JOINT_ANGLES]


@dataclass(frozen=True, eq=False)
class DeformableModel:
    """The paper's deformable 2D body model (Sec. 2.1): five skinned closed contours.

    Attributes
    ----------
    lengths : (14,) ndarray
        Bone lengths in ``BONES`` order, model pixels.
    height_px : float
        Silhouette height (bounding-box rows) in the source frame, model pixels.
    local : (5, K, 2, 2) ndarray
        Per part (``PARTS`` order) and vertex, its (along, perpendicular)
        coordinates in the frame of the part's first and second bone at the source pose.
    weights : (5, K) ndarray
        Weight in [0, 1] of the second bone (the first bone has ``1 - w``).
    source : dict
        Where the model came from (JSON-serialisable).
    """

    lengths: np.ndarray
    height_px: float
    local: np.ndarray
    weights: np.ndarray
    source: dict = field(default_factory=dict)
    kind = "deformable"

    @property
    def K(self) -> int:
        """Vertices per part contour."""
        return int(self.local.shape[1])

    def scaled(self, factor: float) -> "DeformableModel":
        """The same model with lengths and contours multiplied by ``factor`` (weights unchanged)."""
        f = _check_factor(factor)
        return DeformableModel(self.lengths * f, self.height_px * f, self.local * f, self.weights.copy(),
                               _scaled_source(self.source, f))

    def widened(self, factor: float) -> "DeformableModel":
        """The same model with every contour's distance across its bones multiplied by ``factor``."""
        f = _check_factor(factor)
        local = self.local.copy()
        local[..., 1] *= f
        return DeformableModel(self.lengths.copy(), self.height_px, local, self.weights.copy(),
                               _widened_source(self.source, f))

    def pose(self, states) -> np.ndarray:
        """(P, 5, K, 2) part contours at (P, 16) states (see :func:`pftrack.body.skinning.pose_deformable`)."""
        from .skinning import pose_deformable

        return pose_deformable(self, states)

    def joints(self, states) -> np.ndarray:
        """(P, 15, 2) joint positions at (P, 16) states."""
        from .skinning import pose_joints

        return pose_joints(self.lengths, states)


@dataclass(frozen=True, eq=False)
class CardboardModel:
    """The cardboard people baseline (Ju, Black and Yacoob 1996): one rigid trapezoid per real bone.

    Attributes
    ----------
    lengths : (14,) ndarray
    height_px : float
    trapezoids : (10, 4, 2) ndarray
        Per real bone (``BONES[:10]`` order), four (along, perpendicular)
        corners in the bone's own frame.
    source : dict
    """

    lengths: np.ndarray
    height_px: float
    trapezoids: np.ndarray
    source: dict = field(default_factory=dict)
    kind = "cardboard"

    @property
    def K(self) -> int:
        """Vertices per polygon (4)."""
        return int(self.trapezoids.shape[1])

    def scaled(self, factor: float) -> "CardboardModel":
        """The same model with lengths and trapezoids multiplied by ``factor``."""
        f = _check_factor(factor)
        return CardboardModel(self.lengths * f, self.height_px * f, self.trapezoids * f,
                              _scaled_source(self.source, f))

    def widened(self, factor: float) -> "CardboardModel":
        """The same model with every trapezoid's extent across its bone multiplied by ``factor``."""
        f = _check_factor(factor)
        t = self.trapezoids.copy()
        t[..., 1] *= f
        return CardboardModel(self.lengths.copy(), self.height_px, t, _widened_source(self.source, f))

    def pose(self, states) -> np.ndarray:
        """(P, 10, 4, 2) trapezoids at (P, 16) states (see :func:`pftrack.body.cardboard.pose_cardboard`)."""
        from .cardboard import pose_cardboard

        return pose_cardboard(self, states)

    def joints(self, states) -> np.ndarray:
        """(P, 15, 2) joint positions at (P, 16) states."""
        from .skinning import pose_joints

        return pose_joints(self.lengths, states)


BodyModel = DeformableModel | CardboardModel


def _check_factor(factor) -> float:
    f = float(factor)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"scale factor must be a positive finite number, got {factor!r}")
    return f


def _scaled_source(source: dict, f: float) -> dict:
    # The source pose stays in the source frame's pixels; record how far the model has moved from it.
    s = dict(source)
    s["scale_from_source"] = float(s.get("scale_from_source", 1.0)) * f
    return s


def _widened_source(source: dict, f: float) -> dict:
    s = dict(source)
    s["width_from_source"] = float(s.get("width_from_source", 1.0)) * f
    return s


# -- JSON -------------------------------------------------------------------------------------

def model_to_dict(model: BodyModel) -> dict:
    """The JSON object of a model (see the module docstring)."""
    d = {"format": FORMAT, "version": VERSION, "kind": model.kind, "K": model.K,
         "height_px": float(model.height_px), "bones": list(BONES),
         "lengths": [float(v) for v in model.lengths]}
    if isinstance(model, DeformableModel):
        d["parts"] = {p: {"bones": list(PART_BONES[p]),
                          "local": np.round(model.local[i], 6).tolist(),
                          "weights": np.round(model.weights[i], 6).tolist()}
                      for i, p in enumerate(PARTS)}
    else:
        d["trapezoids"] = {b: np.round(model.trapezoids[i], 6).tolist() for i, b in enumerate(REAL_BONES)}
    d["source"] = model.source
    return d


def save_model(model: BodyModel, path: str | Path) -> None:
    """Write a body model as JSON, atomically."""
    write_text_atomic(path, format_model_json(model))


def format_model_json(model: BodyModel) -> str:
    """The model's JSON text: one top-level field per line, one line per part or bone (diffable, compact)."""
    def dump(v):
        return json.dumps(v, separators=(",", ":"))

    lines = []
    for key, value in model_to_dict(model).items():
        if key in ("parts", "trapezoids"):
            inner = ",\n".join(f"  {dump(k)}: {dump(v)}" for k, v in value.items())
            lines.append(f" {dump(key)}: {{\n{inner}\n }}")
        else:
            lines.append(f" {dump(key)}: {dump(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def load_model(path: str | Path) -> BodyModel:
    """Read and validate a body model JSON file.

    Raises
    ------
    ParseError
        The file is missing, not JSON, not a pftrack body model, of another
        version, or any field is missing or malformed; the message names the
        file and the field.
    """
    path = Path(path)
    return model_from_dict(read_json(path), path)


def _array(path, d: dict, key: str, shape: tuple, what: str) -> np.ndarray:
    if key not in d:
        raise ParseError(path, f"{what}: missing field {key!r}")
    try:
        a = np.asarray(d[key], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParseError(path, f"{what}.{key}: expected an array of numbers of shape {shape}") from None
    if a.shape != shape:
        raise ParseError(path, f"{what}.{key}: expected shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ParseError(path, f"{what}.{key}: holds a non-finite number")
    return a


def model_from_dict(d, path: str | Path = "<body model>") -> BodyModel:
    """Validate a decoded JSON object and build the model (``path`` names it in errors)."""
    if not isinstance(d, dict):
        raise ParseError(path, "expected a JSON object at the top level")
    if d.get("format") != FORMAT:
        raise ParseError(path, f"not a pftrack body model (field 'format' must be {FORMAT!r}, "
                               f"got {d.get('format')!r})")
    if d.get("version") != VERSION:
        raise ParseError(path, f"unsupported body model version {d.get('version')!r} "
                               f"(this pftrack reads version {VERSION})")
    kind = d.get("kind")
    if kind not in KINDS:
        raise ParseError(path, f"field 'kind' must be one of {', '.join(KINDS)}, got {kind!r}")
    k = d.get("K")
    if not isinstance(k, int) or isinstance(k, bool) or not 3 <= k <= MAX_K:
        raise ParseError(path, f"field 'K' must be an integer in [3, {MAX_K}], got {k!r}")
    h = d.get("height_px")
    # (A comparison, not math.isfinite: JSON integers may be too large for a float.)
    if not isinstance(h, (int, float)) or isinstance(h, bool) or not 0 < h <= 1e300:
        raise ParseError(path, f"field 'height_px' must be a positive number, got {h!r}")
    if d.get("bones", list(BONES)) != list(BONES):
        raise ParseError(path, "field 'bones' must list the 14 bones in pftrack's order")
    lengths = _array(path, d, "lengths", (N_BONES,), "model")
    if (lengths < 0).any():
        raise ParseError(path, "model.lengths: bone lengths must be >= 0")
    source = d.get("source", {})
    if not isinstance(source, dict):
        raise ParseError(path, "field 'source' must be a JSON object")
    if kind == "deformable":
        parts = d.get("parts")
        if not isinstance(parts, dict):
            raise ParseError(path, "field 'parts' must be an object with the five parts")
        local = np.empty((len(PARTS), k, 2, 2))
        weights = np.empty((len(PARTS), k))
        for i, p in enumerate(PARTS):
            e = parts.get(p)
            if not isinstance(e, dict):
                raise ParseError(path, f"parts: missing part {p!r}")
            if e.get("bones", list(PART_BONES[p])) != list(PART_BONES[p]):
                raise ParseError(path, f"parts.{p}.bones must be {list(PART_BONES[p])}")
            local[i] = _array(path, e, "local", (k, 2, 2), f"parts.{p}")
            weights[i] = _array(path, e, "weights", (k,), f"parts.{p}")
            if ((weights[i] < 0) | (weights[i] > 1)).any():
                raise ParseError(path, f"parts.{p}.weights must lie in [0, 1]")
        return DeformableModel(lengths, float(h), local, weights, source)
    if k != 4:
        raise ParseError(path, f"a cardboard model has K = 4 (trapezoids), got {k}")
    traps = d.get("trapezoids")
    if not isinstance(traps, dict):
        raise ParseError(path, "field 'trapezoids' must be an object with the ten real bones")
    quads = np.empty((len(REAL_BONES), 4, 2))
    for i, b in enumerate(REAL_BONES):
        quads[i] = _array(path, traps, b, (4, 2), "trapezoids")
    return CardboardModel(lengths, float(h), quads, source)
