"""`pftrack track` on a batch: --jobs and --dask give the outputs of a plain run; progress bars, --verbose,
the model outline in the overlay.

The batch: three short gait-model walks (8 frames) rendered as binary PNG masks (100 px tall),
each with its true poses as NAME.csv in an --init folder, tracked with few particles
against a small database of other gait-model walks.
"""

import io
import json
import os
import pty
import re
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from pftrack.database import build_database
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.posesio import PoseTable, read_poses_csv, write_poses_csv
from pftrack.progress import NullBar, Progress, ProgressBar, for_cli, format_bar
from pftrack.render.shapes import default_shapes, holdout_shape
from pftrack.sources import default_motions

FPS = 15.0
NAMES = ("walk_a", "walk_b", "walk_c")


def run(*args, **kw):
    return subprocess.run([sys.executable, "-m", "pftrack", *map(str, args)], capture_output=True, text=True,
                          **kw)


def make_batch(d: Path, n_frames: int = 8, names=NAMES) -> dict:
    """``d/inputs/NAME/`` mask folders, ``d/init/NAME.csv`` truths, ``d/db.npz``; the track arguments."""
    db = build_database(default_motions(3, 3.0, FPS, seed=0), default_shapes()[:2], fps=FPS, height_px=100)
    db.save(d / "db.npz")
    (d / "init").mkdir()
    for i, name in enumerate(names):
        walk = sample_walk(load_default_gait_model(), n_frames, FPS, np.random.default_rng([21 + i, 1]))
        seq = render_validation_sequence(walk, holdout_shape(), FPS, height_px=100, kinds=())
        (d / "inputs" / name).mkdir(parents=True)
        for k, m in enumerate(seq.masks):
            assert cv2.imwrite(str(d / "inputs" / name / f"{k:03d}.png"), np.pad(m, 12))
        write_poses_csv(d / "init" / f"{name}.csv", PoseTable(np.arange(n_frames), np.arange(n_frames) / FPS,
                                                             seq.truth[:, :14], seq.joints + 12))
    return {"dir": d, "names": names, "frames": n_frames,
            "args": ["track", d / "inputs", "--db", d / "db.npz", "--init", d / "init",
                     "--particles", "30", "--layers", "3", "--fps", FPS]}


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    return make_batch(tmp_path_factory.mktemp("batch"))


@pytest.fixture(scope="module")
def plain(batch):
    """The reference: the batch tracked in one process (--jobs 1)."""
    out = batch["dir"] / "out_plain"
    r = run("--quiet", *batch["args"], "--out", out)
    assert r.returncode == 0, r.stderr
    return out


def _comparable_summary(path):
    s = json.loads(Path(path).read_text())
    s.pop("command")
    for e in s["inputs"]:
        e.pop("seconds")
        e.pop("out")
    return s


# -- --jobs and --dask -----------------------------------------------------------------------------

def test_jobs_2_writes_what_jobs_1_writes(batch, plain, tmp_path):
    out = tmp_path / "out"
    r = run("--quiet", *batch["args"], "--out", out, "--jobs", "2")
    assert r.returncode == 0, r.stderr
    for name in batch["names"]:
        assert (out / name / "poses.csv").read_bytes() == (plain / name / "poses.csv").read_bytes(), name
        assert (out / name / "poses.json").read_bytes() == (plain / name / "poses.json").read_bytes(), name
        a, b = (json.loads((o / name / "run.json").read_text()) for o in (out, plain))
        assert a["job_key"] == b["job_key"] and a["frames_per_status"] == b["frames_per_status"]
    s = _comparable_summary(out / "summary.json")
    assert s == _comparable_summary(plain / "summary.json")
    assert [e["name"] for e in s["inputs"]] == list(batch["names"])       # input order, not finish order
    assert s["counts"] == {"done": 3}


def test_dask_cluster_writes_what_the_local_run_writes(batch, plain, tmp_path):
    distributed = pytest.importorskip("distributed", reason="the Dask distributed package is not installed "
                                                            "(pip install 'pftrack[dask]')")
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        r = run("--quiet", *batch["args"], "--out", out, "--dask", cluster.scheduler_address)
    assert r.returncode == 0, r.stderr
    for name in batch["names"]:
        assert (out / name / "poses.csv").read_bytes() == (plain / name / "poses.csv").read_bytes(), name
    assert _comparable_summary(out / "summary.json") == _comparable_summary(plain / "summary.json")


def test_dask_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed", reason="the Dask distributed package is not installed")
    from pftrack.errors import PftrackError
    from pftrack.runner import dask_client

    with pytest.raises(PftrackError, match="cannot connect to the Dask scheduler at tcp://127.0.0.1:9"):
        dask_client("tcp://127.0.0.1:9", timeout=0.5)


def test_jobs_and_dask_exclude_each_other(batch, tmp_path):
    r = run(*batch["args"], "--out", tmp_path / "o", "--jobs", "2", "--dask", "tcp://127.0.0.1:9")
    assert r.returncode == 2 and "exclude each other" in r.stderr


# -- progress and logging --------------------------------------------------------------------------

class FakeTTY(io.StringIO):
    def __init__(self, tty=True):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def fake_clock(step=0.5):
    t = [0.0]

    def clock():
        t[0] += step
        return t[0] - step
    return clock


def test_bar_text_and_redraws():
    # Hand-made: 3 of 8 done fills round(20 * 3 / 8) = 8 of 20 cells.
    assert format_bar("tracking a", 3, 8, "frames", 1.25) == \
        "tracking a  [########------------]  3/8 frames  1.2 s"
    s = FakeTTY()
    bar = ProgressBar(s, "x", 2, "frames", clock=fake_clock())       # start at 0.0, then 0.5, 1.0
    bar(1)
    bar(2)
    assert s.getvalue() == ("\rx  [##########----------]  1/2 frames  0.5 s"
                            "\rx  [####################]  2/2 frames  1.0 s\n")
    bar(2)
    bar.close()                                                      # closed once, nothing more
    assert s.getvalue().count("\n") == 1


def test_bars_only_on_a_terminal_and_not_quiet():
    assert isinstance(Progress(FakeTTY(tty=False)).bar("x", 3), NullBar)
    assert isinstance(Progress(FakeTTY()).bar("x", 3), ProgressBar)
    assert isinstance(for_cli(quiet=True, stream=FakeTTY()).bar("x", 3), NullBar)
    assert isinstance(for_cli(quiet=False, stream=FakeTTY()).bar("x", 3), ProgressBar)
    s = FakeTTY(tty=False)
    p = Progress(s, verbose=True)
    p.bar("x", 3)(1)
    p.log("a log line")
    assert s.getvalue() == "a log line\n"
    q = for_cli(quiet=True, verbose=True, stream=s)
    q.log("not shown")
    assert s.getvalue() == "a log line\n"


def _run_on_a_terminal(args):
    """Run pftrack with stderr on a pseudo-terminal; (exit code, what the terminal got)."""
    master, slave = pty.openpty()
    chunks = []

    def drain():
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:
                return
            if not data:
                return
            chunks.append(data)
    t = threading.Thread(target=drain, daemon=True)
    t.start()
    p = subprocess.run([sys.executable, "-m", "pftrack", *map(str, args)], stdin=subprocess.DEVNULL,
                       stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    t.join(timeout=10)
    os.close(master)
    return p.returncode, b"".join(chunks).decode()


def test_track_on_a_terminal_draws_bars_and_verbose_logs(batch, tmp_path):
    name = batch["names"][0]
    d = batch["dir"]
    out = tmp_path / "o"
    code, text = _run_on_a_terminal(["track", d / "inputs" / name, "--db", d / "db.npz", "--init",
                                     d / "init" / f"{name}.csv", "--particles", "30", "--layers", "3",
                                     "--fps", FPS, "--out", out, "--verbose", "--overlay", "png"])
    assert code == 0, text
    n = len(list((d / "inputs" / name).iterdir()))
    # The last state of each bar: all frames done (the terminal turns \n into \r\n).
    assert re.search(rf"{name}: tracking  \[#{{20}}\]  {n}/{n} frames  [\d.]+ s", text), text
    assert re.search(rf"{name}: overlay  \[#{{20}}\]  {n}/{n} frames", text), text
    assert "background" not in text                     # binary masks: no background model is built
    run_ = json.loads((out / "run.json").read_text())
    log = [ln for ln in text.splitlines() if ln.startswith(f"{name}: silhouettes")]
    assert len(log) == 1, text
    assert (f"silhouettes binary; direction ltr; {FPS:g} fps; database {(d / 'db.npz').resolve()}"
            in log[0]), log[0]
    assert f"{n} frames in " in log[0] and f"{run_['seconds']['per_frame_mean']:.3f} s per frame" in log[0]


def test_overlay_draws_the_model_outline(batch, tmp_path):
    """The overlay frame holds the posed model's outline: white pixels along its rasterised boundary."""
    from pftrack.body import polygons
    from pftrack.likelihood import rasterize
    from pftrack.videotrack import default_body, draw_skeleton, model_contours, silhouette_height

    name = batch["names"][1]
    mask = cv2.imread(str(sorted((batch["dir"] / "inputs" / name).iterdir())[3]), 0)
    t = read_poses_csv(batch["dir"] / "init" / f"{name}.csv")
    body = default_body(silhouette_height(mask > 0), fps=FPS)
    state = np.concatenate([t.angles[3], t.root[3]])
    polys = model_contours(body, state[None])[0]
    img = draw_skeleton(np.zeros_like(mask), body.joints(state[None])[0], polys)
    plain_ = draw_skeleton(np.zeros_like(mask), body.joints(state[None])[0])
    # Independent of the drawing code: the boundaries of the model's own rasterised parts.
    edge = np.zeros(mask.shape, bool)
    for part in polygons(body, state[None])[0]:
        edge |= cv2.morphologyEx(rasterize(part, mask.shape), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    # Anti-aliased white lines: bright grey in all three channels, where the skeleton alone is not.
    white = (img > 100).all(axis=2) & ~(plain_ > 100).any(axis=2)
    assert white.sum() > 0.5 * edge.sum()
    assert white[edge].mean() > 0.5 and (white & ~cv2.dilate(edge.astype(np.uint8), np.ones((5, 5)))).sum() == 0
    # Mirroring the outlines: x' = W - 1 - x.
    m = model_contours(body, state[None], mirror_width=100)[0]
    np.testing.assert_allclose(m[..., 0], 99 - polys[..., 0])
    np.testing.assert_allclose(m[..., 1], polys[..., 1])
