"""Body models of the 2D pose: the paper's deformable model (DM) and the cardboard baseline (CM).

- :class:`DeformableModel`: five closed part contours of K vertices bound to
  the part's two bones by linear blend skinning (paper Sec. 2.1, Fig. 3);
- :class:`CardboardModel`: one rigid trapezoid per real bone (Ju, Black and Yacoob 1996);
- :func:`build_from_render`, :func:`build_from_annotation`: build either from a
  rendered frame's part masks or a real frame's silhouette + 15 joints;
- :func:`save_model`, :func:`load_model`: the JSON file format;
- :class:`PoseScorer`, :func:`polygons`: pose many states at once and score them
  with the distance-transform likelihood (Eq. 13).

See ``docs/body_models.md``.
"""

from .build import DEFAULT_K, build_from_annotation, build_from_render, build_model, read_joints_json, split_parts
from .model import (FORMAT, PART_BONES, PART_CHAINS, VERSION, BodyModel, CardboardModel, DeformableModel,
                    load_model, model_from_dict, model_to_dict, save_model)
from .score import PoseScorer, polygons

__all__ = [
    "DEFAULT_K", "FORMAT", "PART_BONES", "PART_CHAINS", "VERSION", "BodyModel", "CardboardModel",
    "DeformableModel", "PoseScorer", "build_from_annotation", "build_from_render", "build_model",
    "load_model", "model_from_dict", "model_to_dict", "polygons", "read_joints_json", "save_model",
    "split_parts",
]
