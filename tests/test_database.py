"""The motion database: rows, provenance, persistence and clear errors on bad files."""

import json

import numpy as np
import pytest

from pftrack.database import FORMAT_VERSION, MotionDatabase, build_database
from pftrack.errors import ParseError
from pftrack.features import silhouette_feature
from pftrack.motion3d import resample
from pftrack.render.renderer import render_crops
from pftrack.render.shapes import apply_shape, default_shapes
from pftrack.sideview import side_motion, to_camera

from pftrack.synthetic import synthetic_walk


@pytest.fixture(scope="module")
def small_db():
    motions = [to_camera(synthetic_walk(n_frames=60, fps=60.0, speed=1.1)),
               to_camera(synthetic_walk(n_frames=45, fps=60.0, speed=1.5, heading_deg=90))]
    motions[1].name = "other"
    shapes = default_shapes()[:2]
    return build_database(motions, shapes, fps=30.0, height_px=80), motions, shapes


def test_rows_and_provenance(small_db):
    db, motions, shapes = small_db
    assert len(db.sequences) == 4 and db.check() is None
    assert [s.motion for s in db.sequences] == ["synthetic_walk"] * 2 + ["other"] * 2
    assert [s.shape for s in db.sequences] == [shapes[0].name, shapes[1].name] * 2
    # 60 frames at 60 fps span 59/60 s -> 30 frames at 30 fps; 45 -> 23.
    assert [s.n_frames for s in db.sequences] == [30, 30, 23, 23]
    assert db.features.shape == (len(db), 150) and db.angles.shape == (len(db), 14)


def test_rows_equal_an_independent_recomputation(small_db):
    db, motions, shapes = small_db
    s = db.sequences[3]
    m = apply_shape(resample(motions[1], 30.0), shapes[1])
    rows = slice(s.start, s.start + s.n_frames)
    assert np.allclose(db.angles[rows], side_motion(m).angles, atol=1e-4)
    crops = list(render_crops(m, shapes[1], 80))
    assert np.allclose(db.features[s.start + 5], silhouette_feature(crops[5]), atol=1e-6)


def test_save_load_round_trip_and_leave_one_out(small_db, tmp_path):
    db = small_db[0]
    db.save(tmp_path / "db.npz")
    back = MotionDatabase.load(tmp_path / "db.npz")
    for name in ("angles", "root", "features", "seq", "frame", "lengths"):
        assert np.array_equal(getattr(back, name), getattr(db, name)), name
    assert [vars(s) for s in back.sequences] == [vars(s) for s in db.sequences]
    loo = back.without_motion("synthetic_walk")
    assert loo.check() is None and loo.motions == ["other"] and len(loo) == 46
    assert np.array_equal(loo.features, db.features[60:])
    assert not list(tmp_path.glob(".db.npz*"))  # no temporary file left behind


def test_bad_database_files(small_db, tmp_path):
    with pytest.raises(ParseError, match="not found"):
        MotionDatabase.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 this is not a zip")
    with pytest.raises(ParseError, match="junk.npz"):
        MotionDatabase.load(tmp_path / "junk.npz")
    db = small_db[0]
    db.save(tmp_path / "db.npz")
    data = (tmp_path / "db.npz").read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ParseError, match="trunc.npz"):
        MotionDatabase.load(tmp_path / "trunc.npz")
    # Another format version is refused with a message that says what to do.
    with np.load(tmp_path / "db.npz") as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    header["version"] = FORMAT_VERSION + 1
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "v2.npz", **arrays)
    with pytest.raises(ParseError, match="rebuild"):
        MotionDatabase.load(tmp_path / "v2.npz")
    # Inconsistent arrays are caught, not silently used.
    arrays["header"] = np.array(json.dumps(dict(header, version=FORMAT_VERSION)))
    arrays["features"] = arrays["features"][:-1]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ParseError, match="inconsistent"):
        MotionDatabase.load(tmp_path / "bad.npz")
