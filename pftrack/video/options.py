"""The settings of a ``pftrack track`` run and the key that says whether an input is already done."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import PftrackError

INIT_FRAMES = 2          # the tracker starts from the poses of frames 0 and 1
DEFAULT_FPS = 25.0       # a frames folder with neither --fps nor a database
MODEL_KINDS = ("deformable", "cardboard")


# Options added after run.json's job key was first written, with their defaults.
_LATER_OPTIONS = {"input_kind": "auto"}


@dataclass
class TrackOptions:
    """Settings of a ``pftrack track`` run shared by all its inputs."""

    db: str | None = None
    body: str | None = None
    init: str | None = None
    masks: str | None = None
    save_masks: bool = False
    overlay: str = "none"            # none, png, mp4
    fps: float | None = None
    segmentation: str = "auto"       # auto, binary, median (alias background), mog2, knn
    direction: str = "auto"          # auto, ltr, rtl
    input_kind: str = "auto"         # auto, video, aligned (pftrack.video.kind)
    settings: dict = field(default_factory=dict)
    seed: int = 0
    model_kind: str | None = None
    force: bool = False
    argv: list | None = None


def job_key(path: str | Path, opts: TrackOptions) -> str:
    """A 16-hex-digit key of the input and every option that changes its outputs.

    ``force`` and ``argv`` are left out: they change how a run goes, not what it writes.
    Options added later are left out at their default, so the runs of earlier versions
    keep their keys (and are not redone).
    """
    d = asdict(opts)
    for k in ("force", "argv"):
        d.pop(k)
    for k, default in _LATER_OPTIONS.items():
        if d[k] == default:
            d.pop(k)
    d["input"] = str(Path(path).resolve())
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def is_done(out_dir: str | Path, key: str) -> bool:
    """Does ``out_dir/run.json`` record the job ``key`` (:func:`job_key`)?"""
    try:
        return json.loads((Path(out_dir) / "run.json").read_text()).get("job_key") == key
    except (OSError, ValueError, AttributeError):
        return False


def check_choice(what: str, value: str, choices: tuple[str, ...]) -> None:
    """Refuse an option value outside ``choices`` (the CLI checks them; Python callers may not).

    Raises
    ------
    PftrackError
        ``unknown <what> '<value>': pass one of ...``.
    """
    if value not in choices:
        raise PftrackError(f"unknown {what} {value!r}: pass one of {', '.join(choices)}")
