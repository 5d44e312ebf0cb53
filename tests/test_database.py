"""The motion database: rows, provenance, persistence and clear errors on bad files."""

import json

import numpy as np
import pytest

from pftrack.database import FORMAT_VERSION, MotionDatabase, build_database
from pftrack.angles import wrap_deg
from pftrack.errors import ParseError, PftrackError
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


def _small_db():
    from pftrack.database import MotionDatabase, SequenceInfo

    rng = np.random.default_rng(0)
    n = [7, 5]
    t = np.arange(sum(n), dtype=float)
    angles = np.tile(np.linspace(-30, 30, 14), (sum(n), 1)) + t[:, None]
    angles[:, 0] = wrap_deg(170.0 + 4.0 * t)            # torso crosses +-180 (the short way round)
    seqs = [SequenceInfo("a/s", "a", "s", 30.0, 0, n[0]), SequenceInfo("b/s", "b", "s", 30.0, n[0], n[1])]
    seq = np.repeat([0, 1], n).astype(np.int32)
    frame = np.concatenate([np.arange(k) for k in n]).astype(np.int32)
    return MotionDatabase(angles.astype(np.float32), rng.normal(size=(sum(n), 2)).astype(np.float32),
                          rng.uniform(size=(sum(n), 150)).astype(np.float32), seq, frame,
                          np.ones((2, 14), np.float32), seqs, 30.0, {})


def test_resampling_to_half_the_rate_keeps_every_other_row():
    db = _small_db()
    half = db.resampled(15.0)
    assert half.check() is None and half.fps == 15.0 and half.meta["resampled_from_fps"] == 30.0
    rows = np.concatenate([np.arange(0, 7, 2), 7 + np.arange(0, 5, 2)])
    np.testing.assert_allclose(half.angles, db.angles[rows], atol=1e-4)
    np.testing.assert_array_equal(half.features, db.features[rows])
    np.testing.assert_array_equal(half.root, db.root[rows])
    assert [s.n_frames for s in half.sequences] == [4, 3]


def test_resampling_to_twice_the_rate_interpolates_the_short_way_round():
    db = _small_db()
    dbl = db.resampled(60.0)
    assert [s.n_frames for s in dbl.sequences] == [13, 9] and dbl.check() is None
    a, b = db.angles[0].astype(float), db.angles[1].astype(float)
    mid = dbl.angles[1].astype(float)
    # Hand-computed: the torso goes 170, 174, 178, -178 (= 182), ...: the midpoint of rows 0 and 1 is 172;
    # that of rows 2 and 3 (crossing 180) is 180, not 0.
    np.testing.assert_allclose(mid[1:], (a[1:] + b[1:]) / 2, atol=1e-4)
    assert mid[0] == pytest.approx(172.0)
    assert abs(wrap_deg(dbl.angles[5, 0] - 180.0)) < 1e-3
    np.testing.assert_allclose(dbl.features[1], (db.features[0] + db.features[1]) / 2, atol=1e-6)
    assert np.all((dbl.angles > -180) & (dbl.angles <= 180))


def test_resampling_to_a_bad_rate_is_refused():
    with pytest.raises(PftrackError, match="cannot resample"):
        _small_db().resampled(0.0)
