"""One input through the stages: source, silhouettes, kind, body and database, direction, start, track, outputs."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

from ..fileio import write_text_atomic
from ..progress import DISABLED, Progress
from .body import fit_default_width, input_body, load_body
from .direction import orient_and_start
from .initialise import init_path_for
from .kind import input_kind, unknown_rate_warning
from .labels import load_init
from .motiondb import database_at, load_database
from .options import INIT_FRAMES, TrackOptions, job_key
from .outputs import saving_masks, write_outputs
from .overlay import model_contours
from .rate import rate_from_gait
from .record import inputs_record, track_record
from .silhouettes import input_silhouettes
from .source import frame_rate, frame_rate_source, open_input
from .track import poses_table, run_tracker, stage_settings


def track_input(name: str, path: Path, out_dir: Path, opts: TrackOptions, n_inputs: int = 1,
                cache_dir: Path | None = None, progress: Progress | None = None,
                warn: Callable | None = None) -> dict:
    """Track one frames folder or video into ``out_dir``; returns the content of ``run.json``.

    Parameters
    ----------
    name : the input's name (its folder in a batch, warnings, ``--init DIR/<name>.json``)
    path : frames folder or video
    out_dir : where its outputs go; ``run.json`` is written last
    opts : TrackOptions of the run
    n_inputs : inputs in the batch (``--init`` and ``--masks`` name a folder when several)
    cache_dir : where the default database is cached (default ``out_dir/.cache``)
    progress : draws a bar per long step: the background model, the tracked frames, the overlays
    warn : called with warnings

    Raises
    ------
    PftrackError
        Any user error of this input (its files, its options, no person in frames 0 and 1).
    """
    from ..track.tracker import TrackerSettings

    t_start = time.perf_counter()
    progress = progress or DISABLED
    path, out_dir = Path(path), Path(out_dir)
    source = open_input(path)
    init_path = init_path_for(name, path, opts.init, n_inputs)
    init = load_init(init_path) if init_path is not None else None
    body = load_body(opts)
    db, db_path = load_database(opts.db)
    db_fps = db.fps if db is not None else None
    fps, fps_source = frame_rate(opts, source, db_fps), frame_rate_source(opts, source, db_fps)

    settings = TrackerSettings(**opts.settings)
    masks = input_silhouettes(name, source, opts, n_inputs, progress, fps, settings.fill_unobservable)
    settings = stage_settings(settings, masks.kind)
    kind = input_kind(masks.head, opts.input_kind)
    if warn and (said := unknown_rate_warning(name, kind, fps, fps_source)):
        warn(said)
    body = input_body(body, masks.first_seconds, opts, fps, warn)
    db, db_path = database_at(db, db_path, fps, cache_dir or out_dir / ".cache", warn, progress)

    frame, direction_record, start = orient_and_start(masks.head, kind, opts.direction, init, init_path, db,
                                                      body, settings.weights, opts.seed)
    head = [frame.mask(m) for m in masks.head]
    width_factor = None
    if not opts.body:
        body, width_factor = fit_default_width(body, head[:INIT_FRAMES], start.states)

    t1 = time.perf_counter()
    stream = saving_masks(masks, out_dir / "masks") if opts.save_masks else iter(masks)
    bar = progress.bar(f"{name}: tracking", len(source))
    hidden = frame.masks(masks.unobservable) if masks.unobservable is not None else None
    result = run_tracker(frame.masks(stream), start.states, db, body, settings, opts.seed, bar, hidden)
    bar.close()
    t2 = time.perf_counter()
    for line in masks.person.warnings() if warn else ():
        warn(f"warning: {name}: {line}")

    table = poses_table(result, frame, fps)
    gait_rate = rate_from_gait(table.angles) if unknown_rate_warning(name, kind, fps, fps_source) else None
    if warn and gait_rate is not None:
        warn(f"warning: {name}: the tracked stride takes {gait_rate['stride_frames']:g} frames; at a typical "
             f"stride of {gait_rate['assumed_stride_s']:g} s the rate is about {gait_rate['fps']:g} fps "
             f"({gait_rate['fps_range'][0]:g}-{gait_rate['fps_range'][1]:g}): if it differs from {fps:g}, "
             f"track again with --fps")
    run = {
        "pftrack_run": 1,
        "command": opts.argv,
        "job_key": job_key(path, opts),
        "inputs": inputs_record(name, path, source, len(table), masks.shape, db_path, opts, init_path),
        "initialisation": start.record,
        "silhouettes": masks.kind, "background_model": masks.background_model,
        "frames_emptied": masks.person.summary(),
        "input_kind": kind.record(),
        **frame.record(), "direction_method": direction_record,
        "fps_source": fps_source,
        "fps_from_gait": gait_rate,
        **track_record(result, settings, opts.seed, fps, body, db, t1 - t_start, t2 - t1),
        "outputs": ["poses.csv", "poses.json", "angles.png", "run.json"],
    }
    run["body"]["source"] = "file" if opts.body else "default (fitted to the silhouette height and width)"
    run["body"]["width_factor"] = width_factor

    def contours(t, states=result.states):
        # Posed frame by frame: the outlines of a whole long video would cost ~8 kB per frame.
        return model_contours(body, states[t:t + 1], frame.width if frame.mirrored else None)[0]

    write_outputs(out_dir, name, table, run, source, opts, contours, progress, warn)
    run["seconds"]["total"] = round(time.perf_counter() - t_start, 4)
    write_text_atomic(out_dir / "run.json", json.dumps(run, indent=2) + "\n")
    return run
