"""Mocap readers, 3D kinematics, BVH export and conversion to Motion3D."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pftrack.errors import ParseError, PftrackError
from pftrack.motion3d import RENDER_JOINTS, SEGMENTS, Motion3D, segment_lengths
from pftrack.mocap.amc import read_amc
from pftrack.mocap.asf import read_asf
from pftrack.mocap.bvh import UNIT_CANDIDATES, read_bvh
from pftrack.mocap.bvh_export import write_bvh
from pftrack.mocap.kinematics import asf_forward, bvh_forward
from pftrack.mocap.load import find_trials, load_motion, read_trials_csv
from pftrack.mocap.points import render_positions

INCH = 0.0254


# --------------------------------------------------------------------------- shared data

@pytest.fixture(scope="module")
def trials(cmu_dir):
    return [(t, t.load()) for t in read_trials_csv(cmu_dir)]


def walk_direction(m: Motion3D) -> np.ndarray:
    d = m.joint("root")[-1] - m.joint("root")[0]
    d[1] = 0.0
    return d / np.linalg.norm(d)


def test_parse_every_trial(cmu_dir, trials):
    listed = (cmu_dir / "trials.csv").read_text().splitlines()[1:]
    assert len(trials) == len(listed) == 29
    for t, m in trials:
        assert m.n_frames == t.frames  # Trial.load also checks this
        assert m.fps == t.fps and m.name == t.trial
        assert np.isfinite(m.positions).all()
        assert m.meta["units_to_m"] == pytest.approx(INCH / 0.45)
        # Y is up: the head is above the feet, which touch the floor (y ~ 0).
        assert (m.joint("head_top")[:, 1] > m.joint("l_ankle")[:, 1] + 1.0).all()
        assert abs(m.positions[..., 1].min()) < 0.1


RIGID = ["l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle",
         "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist"]


def test_rigid_segment_lengths_constant(trials):
    # Render segments that are one ASF bone (or a dof-less bone fixed to its parent) never stretch.
    idx = [SEGMENTS.index(n) for n in RIGID]
    for t, m in trials:
        L = segment_lengths(m)[:, idx]
        assert (L.std(axis=0) / L.mean(axis=0) < 1e-6).all(), t.trial
        thigh = L[0, RIGID.index("l_knee")]
        assert 0.3 < thigh < 0.55, (t.trial, thigh)


def test_root_speed_is_walking(trials):
    for t, m in trials:
        d = m.joint("root")[-1] - m.joint("root")[0]
        speed = np.hypot(d[0], d[2]) / ((m.n_frames - 1) / m.fps)
        assert 0.9 < speed < 1.7, (t.trial, speed)


def _switches(x: np.ndarray, h: float) -> int:
    state, n = 0, 0
    for v in x:
        s = 1 if v > h else (-1 if v < -h else 0)
        if s and s != state:
            n += state != 0
            state = s
    return n


def test_feet_alternate_and_thighs_in_antiphase(trials):
    for t, m in trials:
        d = walk_direction(m)
        lead = (m.joint("l_ankle") - m.joint("r_ankle")) @ d
        assert _switches(lead, 0.05) >= 3, t.trial

        def thigh(side):
            v = m.joint(f"{side}_knee") - m.joint(f"{side}_hip")
            return np.degrees(np.arctan2(v @ d, -v[:, 1]))

        assert np.corrcoef(thigh("l"), thigh("r"))[0, 1] < -0.7, t.trial


def test_left_is_subjects_left(trials):
    for t, m in trials:
        left = np.cross([0.0, 1.0, 0.0], walk_direction(m))  # up x forward
        for a, b in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder")):
            assert np.mean((m.joint(a) - m.joint(b)) @ left) > 0.1, (t.trial, a)


def _reference_fk(skel, amc, frames):
    """Slow per-frame Acclaim FK with scipy rotations (AMCParser semantics): bone end positions, ASF units."""
    out = []
    for f in frames:
        ends, glob = {}, {}
        ch = {n: v[f] for n, v in amc.channels.items()}

        def euler(axes, vals):
            return Rotation.from_euler("".join(axes), vals, degrees=True).as_matrix().reshape(3, 3) if axes else np.eye(3)

        rv = [(d[1], ch["root"][k]) for k, d in enumerate(skel.root_order) if d[0] == "r"]
        C = euler([a.lower() for a in skel.root_axis],
                  [skel.root_orientation["xyz".index(a.lower())] for a in skel.root_axis])
        glob["root"] = C @ euler([a for a, _ in rv], [v for _, v in rv]) @ C.T
        ends["root"] = np.array([ch["root"][skel.root_order.index(a)] for a in ("tx", "ty", "tz")])

        def visit(n):
            b = skel.bones[n]
            C = euler([a.lower() for a in b.axis_order], [b.axis["xyz".index(a.lower())] for a in b.axis_order])
            vals = ch.get(n, np.zeros(len(b.dof)))
            M = euler([d[1] for d in b.dof], list(vals))
            glob[n] = glob[b.parent] @ C @ M @ np.linalg.inv(C)
            ends[n] = ends[b.parent] + glob[n] @ (b.direction * b.length)
            for c in b.children:
                visit(c)

        for c in skel.root_children:
            visit(c)
        out.append(ends)
    return out


def test_asf_fk_matches_independent_reference(cmu_dir):
    skel = read_asf(cmu_dir / "07" / "07.asf")
    amc = read_amc(cmu_dir / "07" / "07_01.amc", skel)
    seg = asf_forward(skel, amc)
    frames = [0, 57, 200, 315]
    for f, ref in zip(frames, _reference_fk(skel, amc, frames)):
        for n, p in ref.items():
            np.testing.assert_allclose(seg.end[n][f], p * skel.units_to_m, atol=1e-12)


# --------------------------------------------------------------------------- tiny hand-made cases

def tiny_asf(bone_a: str = "direction 0 1 0\n     length 1\n     axis 0 0 0 XYZ\n     dof rx",
             angle: str = "deg", root_order: str = "TX TY TZ RX RY RZ") -> str:
    return f"""# tiny skeleton for hand-checked answers
:version 1.10
:name tiny
:units
  mass 1.0
  length 1.0   # so one unit is one inch
  angle {angle}
:documentation
  two bones in a chain
:root
   order {root_order}
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     {bone_a}
  end
  begin
     id 2
     name b
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root a
    a b
  end
"""


def _tiny(tmp_path, asf_text: str, amc_text: str, name="t"):
    (tmp_path / f"{name}.asf").write_bytes(asf_text.encode())
    (tmp_path / f"{name}.amc").write_bytes(amc_text.encode())
    skel = read_asf(tmp_path / f"{name}.asf")
    return asf_forward(skel, read_amc(tmp_path / f"{name}.amc", skel))


def test_two_bone_chain_rx90(tmp_path):
    seg = _tiny(tmp_path, tiny_asf(), ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\na 90\n2\nroot 0 0 0 0 0 0\na 0\n")
    # Rx(90) turns +y into +z; b follows a.
    np.testing.assert_allclose(seg.end["a"][0], [0, 0, INCH], atol=1e-15)
    np.testing.assert_allclose(seg.end["b"][0], [0, 0, 2 * INCH], atol=1e-15)
    np.testing.assert_allclose(seg.origin["b"], seg.end["a"])
    np.testing.assert_allclose(seg.end["b"][1], [0, 2 * INCH, 0], atol=1e-15)


def test_axis_matrix_conjugates_the_dof(tmp_path):
    # axis z=90: the bone's x axis is world y, so "rx 90" turns about y: +x -> -z.
    bone = "direction 1 0 0\n     length 1\n     axis 0 0 90 XYZ\n     dof rx"
    seg = _tiny(tmp_path, tiny_asf(bone), "1\nroot 0 0 0 0 0 0\na 90\n")
    np.testing.assert_allclose(seg.end["a"][0], [0, 0, -INCH], atol=1e-15)


@pytest.mark.parametrize("dof, expected", [("rx rz", [1, 0, 0]), ("rz rx", [0, -1, 0])])
def test_dofs_apply_in_listed_order(tmp_path, dof, expected):
    # +z: rx 90 -> -y, then rz 90 -> +x; the other way round rz leaves +z alone and rx gives -y.
    bone = f"direction 0 0 1\n     length 1\n     axis 0 0 0 XYZ\n     dof {dof}\n     limits (-180 180)\n            (-180 180)"
    seg = _tiny(tmp_path, tiny_asf(bone), "1\nroot 0 0 0 0 0 0\na 90 90\n")
    np.testing.assert_allclose(seg.end["a"][0], np.array(expected) * INCH, atol=1e-15)


def test_root_translation_and_rotation(tmp_path):
    bone = "direction 1 0 0\n     length 1\n     axis 0 0 0 XYZ"
    seg = _tiny(tmp_path, tiny_asf(bone), "1\nroot 1 2 3 0 90 0\n")
    np.testing.assert_allclose(seg.origin["root"][0], np.array([1, 2, 3]) * INCH)
    np.testing.assert_allclose(seg.end["a"][0], np.array([1, 2, 2]) * INCH, atol=1e-15)


def test_radians_equal_degrees(tmp_path, cmu_dir):
    skel = read_asf(cmu_dir / "07" / "07.asf")
    amc = read_amc(cmu_dir / "07" / "07_01.amc", skel)
    lines = [":FULLY-SPECIFIED", ":RADIANS"]
    for f in range(40):
        lines.append(str(f + 1))
        for n, v in amc.channels.items():
            dof = skel.root_order if n == "root" else skel.bones[n].dof
            vals = [np.deg2rad(x) if d[0] == "r" else x for d, x in zip(dof, v[f])]
            lines.append(n + " " + " ".join(repr(float(x)) for x in vals))
    (tmp_path / "rad.amc").write_text("\n".join(lines) + "\n")
    rad = asf_forward(skel, read_amc(tmp_path / "rad.amc", skel))
    deg = asf_forward(skel, amc)
    for n in deg.names:
        np.testing.assert_allclose(rad.end[n], deg.end[n][:40], atol=1e-12)
    # An ASF in radians reads like the same ASF in degrees.
    bone = "direction 1 0 0\n     length 1\n     axis 0 0 {} XYZ\n     dof rx"
    a = _tiny(tmp_path, tiny_asf(bone.format(90)), ":DEGREES\n1\nroot 0 0 0 0 0 0\na 30\n", "d")
    b = _tiny(tmp_path, tiny_asf(bone.format(np.pi / 2), angle="rad"), ":RADIANS\n1\nroot 0 0 0 0 0 0\na 0.5235987755982988\n", "r")
    np.testing.assert_allclose(a.end["a"], b.end["a"], atol=1e-15)


def test_crlf_equals_lf_and_comments_are_ignored(tmp_path, cmu_dir):
    asf = (cmu_dir / "07" / "07.asf").read_text()
    amc = "".join((cmu_dir / "07" / "07_01.amc").read_text().splitlines(keepends=True)[:3 + 30 * 10])
    (tmp_path / "crlf.asf").write_bytes(asf.replace("\n", "\r\n").encode())
    (tmp_path / "crlf.amc").write_bytes(amc.replace("\n", "\r\n").encode())
    commented = amc.replace("\nroot ", "\n# a comment line\n   \nroot ").replace("\nlfemur ", "\n  lfemur ")
    commented = commented.replace("\nrtibia ", "\n# ltibia 1 2 3\nrtibia ").replace(":DEGREES", ":DEGREES # unit")
    (tmp_path / "lf.amc").write_text(commented)
    sk_lf = read_asf(cmu_dir / "07" / "07.asf")
    sk_crlf = read_asf(tmp_path / "crlf.asf")
    a = asf_forward(sk_lf, read_amc(tmp_path / "lf.amc", sk_lf))
    b = asf_forward(sk_crlf, read_amc(tmp_path / "crlf.amc", sk_crlf))
    assert a.n_frames == b.n_frames == 10
    for n in a.names:
        np.testing.assert_array_equal(a.end[n], b.end[n])
    # 35.asf ships with CRLF: as LF it is the same skeleton.
    raw = (cmu_dir / "35" / "35.asf").read_bytes()
    assert b"\r\n" in raw
    (tmp_path / "35lf.asf").write_bytes(raw.replace(b"\r\n", b"\n"))
    s1, s2 = read_asf(cmu_dir / "35" / "35.asf"), read_asf(tmp_path / "35lf.asf")
    assert list(s1.bones) == list(s2.bones)
    assert all(np.array_equal(s1.bones[n].direction, s2.bones[n].direction) for n in s1.bones)
    assert s1.bones["lfemur"].limits == [(-160.0, 20.0), (-70.0, 70.0), (-60.0, 70.0)]


# --------------------------------------------------------------------------- BVH

TINY_BVH = """HIERARCHY
ROOT Hips
{{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Child
  {{
    OFFSET 0 0 1
    CHANNELS 3 {order}
    End Site
    {{
      OFFSET 0 1 0
    }}
  }}
}}
MOTION
Frames: 1
Frame Time: 0.5
1 2 3 0 90 0 90 90 0
"""


@pytest.mark.parametrize("order, end", [("Zrotation Xrotation Yrotation", [1, 0, 3]),
                                        ("Xrotation Zrotation Yrotation", [0, 1, 3])])
def test_bvh_hand_computed(tmp_path, order, end):
    p = tmp_path / "tiny.bvh"
    p.write_text(TINY_BVH.format(order=order))
    bvh = read_bvh(p, units_to_m=1.0)
    assert bvh.frame_time == 0.5 and bvh.units_source == "given"
    seg = bvh_forward(bvh)
    # Root Rx(90): child offset +z -> -y.
    np.testing.assert_allclose(seg.origin["Child"][0], [1, 1, 3], atol=1e-12)
    np.testing.assert_allclose(seg.end["Child"][0], end, atol=1e-12)
    np.testing.assert_allclose(seg.end["Hips"][0], seg.origin["Child"][0])


def cgspeed_bvh(scale: float) -> str:
    """A CMU-cgspeed-style BVH (rest pose in metres divided by ``scale``), two frames."""
    m = 1.0 / scale
    tree = [  # name, parent, offset (m), end site
        ("Hips", None, (0, 0, 0)), ("LHipJoint", "Hips", (0, 0, 0)), ("LeftUpLeg", "LHipJoint", (0.09, -0.07, 0)),
        ("LeftLeg", "LeftUpLeg", (0, -0.40, 0)), ("LeftFoot", "LeftLeg", (0, -0.42, 0)),
        ("LeftToeBase", "LeftFoot", (0, -0.05, 0.12)),
        ("RHipJoint", "Hips", (0, 0, 0)), ("RightUpLeg", "RHipJoint", (-0.09, -0.07, 0)),
        ("RightLeg", "RightUpLeg", (0, -0.40, 0)), ("RightFoot", "RightLeg", (0, -0.42, 0)),
        ("RightToeBase", "RightFoot", (0, -0.05, 0.12)),
        ("LowerBack", "Hips", (0, 0, 0)), ("Spine", "LowerBack", (0, 0.2, 0)), ("Spine1", "Spine", (0, 0.2, 0)),
        ("Neck", "Spine1", (0, 0.1, 0)), ("Neck1", "Neck", (0, 0.05, 0)), ("Head", "Neck1", (0, 0.05, 0)),
        ("LeftShoulder", "Spine1", (0, 0.1, 0)), ("LeftArm", "LeftShoulder", (0.18, 0, 0)),
        ("LeftForeArm", "LeftArm", (0.28, 0, 0)), ("LeftHand", "LeftForeArm", (0.25, 0, 0)),
        ("RightShoulder", "Spine1", (0, 0.1, 0)), ("RightArm", "RightShoulder", (-0.18, 0, 0)),
        ("RightForeArm", "RightArm", (-0.28, 0, 0)), ("RightHand", "RightForeArm", (-0.25, 0, 0)),
    ]
    kids = {n: [c for c, p, _ in tree if p == n] for n, _, _ in tree}
    off = {n: o for n, _, o in tree}
    out, nch = ["HIERARCHY"], 0

    def emit(n, depth):
        nonlocal nch
        pad = "\t" * depth
        out.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {n}\n{pad}{{")
        out.append(pad + "\tOFFSET " + " ".join(f"{x * m:.6f}" for x in off[n]))
        if depth == 0:
            out.append(pad + "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
            nch += 6
        else:
            out.append(pad + "\tCHANNELS 3 Zrotation Yrotation Xrotation")
            nch += 3
        for c in kids[n]:
            emit(c, depth + 1)
        if not kids[n]:
            out.append(f"{pad}\tEnd Site\n{pad}\t{{\n{pad}\t\tOFFSET 0 {0.1 * m:.6f} 0\n{pad}\t}}")
        out.append(pad + "}")

    emit("Hips", 0)
    row0 = [0, 0.95 * m, 0] + [0] * (nch - 3)
    row1 = [0.01 * m, 0.95 * m, 0.02 * m] + [1.0] * (nch - 3)
    out += ["MOTION", "Frames: 2", "Frame Time: 0.0333333",
            " ".join(map(str, row0)), " ".join(map(str, row1))]
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("unit", sorted(UNIT_CANDIDATES))
def test_bvh_units_guess_and_cgspeed_names(tmp_path, unit):
    factor = UNIT_CANDIDATES[unit]
    p = tmp_path / "cg.bvh"
    p.write_text(cgspeed_bvh(factor))
    m = load_motion(p)
    assert m.meta["units_to_m"] == factor and unit in m.meta["units_source"]
    assert m.fps == pytest.approx(30.0, rel=1e-5)
    f0 = m.positions[0]
    ix = {n: i for i, n in enumerate(RENDER_JOINTS)}
    np.testing.assert_allclose(f0[ix["root"]], [0, 0.95, 0], atol=1e-5)
    np.testing.assert_allclose(f0[ix["l_hip"]], [0.09, 0.88, 0], atol=1e-5)  # origin(LeftUpLeg)
    np.testing.assert_allclose(f0[ix["r_ankle"]], [-0.09, 0.06, 0], atol=1e-5)  # origin(RightFoot)
    np.testing.assert_allclose(f0[ix["l_toe"]], [0.09, 0.01 + 0.1, 0.12], atol=1e-5)  # end(LeftToeBase)
    np.testing.assert_allclose(f0[ix["neck"]], [0, 1.45, 0], atol=1e-5)
    np.testing.assert_allclose(f0[ix["head_top"]], [0, 1.65, 0], atol=1e-5)
    np.testing.assert_allclose(f0[ix["r_wrist"]], [-0.71, 1.45, 0], atol=1e-5)
    np.testing.assert_allclose(f0[ix["l_hand"]], [0.71, 1.55, 0], atol=1e-5)  # end(LeftHand) = End Site


def test_unknown_skeleton_names_raise(tmp_path):
    p = tmp_path / "odd.bvh"
    p.write_text(TINY_BVH.format(order="Zrotation Xrotation Yrotation"))
    with pytest.raises(ParseError) as e:
        load_motion(p, units_to_m=1.0)
    assert "odd.bvh" in str(e.value) and "l_knee" in str(e.value) and "Child" in str(e.value)


def test_bvh_round_trip(tmp_path, cmu_dir):
    skel = read_asf(cmu_dir / "07" / "07.asf")
    amc = read_amc(cmu_dir / "07" / "07_01.amc", skel)
    out = tmp_path / "07_01.bvh"
    write_bvh(out, skel, amc, fps=120)
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]  # no temporary left behind
    back = load_motion(out)
    ref = load_motion(cmu_dir / "07" / "07_01.amc", asf=cmu_dir / "07" / "07.asf")
    assert back.meta["units_to_m"] == 1.0 and back.fps == pytest.approx(120.0)
    assert back.n_frames == ref.n_frames == 316
    assert np.abs(back.positions - ref.positions).max() <= 1e-6
    # Every ASF bone end, not only the render joints.
    seg_b, seg_a = bvh_forward(read_bvh(out)), asf_forward(skel, amc)
    assert max(np.abs(seg_b.end[n] - seg_a.end[n]).max() for n in skel.bones) <= 1e-6


# --------------------------------------------------------------------------- loading and listing

def test_load_motion_defaults_and_errors(cmu_dir, tmp_path):
    m = load_motion(cmu_dir / "07" / "07_01.amc")  # the ASF is found beside the AMC
    assert m.fps == 120 and m.name == "07_01" and m.meta["format"] == "asf/amc"
    assert m.meta["asf"].endswith("07.asf") and "120" in m.meta["fps_source"]
    m30 = load_motion(cmu_dir / "35" / "30fps" / "35_02.amc", fps=30)  # ASF in the parent folder
    assert m30.fps == 30 and m30.meta["asf"].endswith("35.asf")
    half = load_motion(cmu_dir / "07" / "07_01.amc", units_to_m=INCH / 0.9)
    np.testing.assert_allclose(half.positions, m.positions / 2, atol=1e-12)
    with pytest.raises(PftrackError):
        load_motion(tmp_path / "x.c3d")
    with pytest.raises(PftrackError):
        load_motion(cmu_dir / "07" / "07_01.amc", fps=0)


def test_find_trials_without_listing(tmp_path, cmu_dir):
    (tmp_path / "07").mkdir()
    for name in ("07.asf", "07_01.amc", "07_02.amc"):
        os.symlink(cmu_dir / "07" / name, tmp_path / "07" / name)
    skel = read_asf(cmu_dir / "07" / "07.asf")
    write_bvh(tmp_path / "07" / "07_01x.bvh", skel, read_amc(cmu_dir / "07" / "07_01.amc", skel), fps=120)
    found = find_trials(tmp_path)
    assert [t.amc.name for t in found] == ["07_01.amc", "07_01x.bvh", "07_02.amc"]
    assert found[0].asf == tmp_path / "07" / "07.asf" and found[0].fps == 120
    assert found[1].asf is None and found[1].load().fps == pytest.approx(120)
    assert len(find_trials(cmu_dir)) == 29


# --------------------------------------------------------------------------- malformed input

def _raises_at(fn, path: Path, line: int | None):
    with pytest.raises(ParseError) as e:
        fn(path)
    assert path.name in str(e.value), str(e.value)
    if line is not None:
        assert e.value.line == line, str(e.value)
        assert f":{line}:" in str(e.value)
    return e.value


@pytest.fixture(scope="module")
def amc_lines(cmu_dir):
    return (cmu_dir / "07" / "07_01.amc").read_text().splitlines()


def _amc_case(tmp_path, cmu_dir, lines):
    p = tmp_path / "bad.amc"
    p.write_text("\n".join(lines) + "\n")
    skel = read_asf(cmu_dir / "07" / "07.asf")
    return p, (lambda q: read_amc(q, skel))


def _line_of(lines, prefix, occurrence=0):
    hits = [i for i, s in enumerate(lines) if s.startswith(prefix)]
    return hits[occurrence]


@pytest.mark.parametrize("case", ["truncate_mid_line", "truncate_mid_frame", "abc", "drop_value", "extra_value",
                                  "unknown_bone", "nan", "overflow", "duplicate_bone", "skipped_frame", "empty",
                                  "only_header", "non_utf8"])
def test_malformed_amc(tmp_path, cmu_dir, amc_lines, case):
    lines = list(amc_lines[:3 + 30 * 20])  # header + 20 frames
    k = _line_of(lines, "lfemur", 7)  # 0-based index of a line deep inside frame 8
    expect = k + 1
    if case == "truncate_mid_line":
        lines = lines[:k] + [" ".join(lines[k].split()[:2])]
    elif case == "truncate_mid_frame":
        lines = lines[:k + 1]
    elif case == "abc":
        toks = lines[k].split()
        lines[k] = " ".join(toks[:2] + ["abc"] + toks[3:])
    elif case == "drop_value":
        lines[k] = " ".join(lines[k].split()[:-1])
    elif case == "extra_value":
        lines[k] += " 1.0"
    elif case == "unknown_bone":
        lines[k] = lines[k].replace("lfemur", "lfemurr")
    elif case == "nan":
        lines[k] = lines[k].rsplit(" ", 1)[0] + " nan"
    elif case == "overflow":
        lines[k] = lines[k].rsplit(" ", 1)[0] + " 1e999"
    elif case == "duplicate_bone":
        lines.insert(k + 1, lines[k])
        expect = k + 2
    elif case == "skipped_frame":
        j = _line_of(lines, "9")
        lines[j] = "10"
        expect = j + 1
    elif case == "empty":
        lines, expect = [], 1
    elif case == "only_header":
        lines, expect = lines[:3], 3
    p, fn = _amc_case(tmp_path, cmu_dir, lines)
    if case == "non_utf8":
        data = p.read_bytes().split(b"\n")
        data[k] = data[k].replace(b"lfemur", b"lf\xe9mur")
        p.write_bytes(b"\n".join(data))
    _raises_at(fn, p, expect)


TINY_AMC = "1\nroot 0 0 0 0 0 0\na 90\n"


@pytest.mark.parametrize("case", ["duplicate_bone", "unknown_in_hierarchy", "cycle", "bad_dof", "abc_length",
                                  "missing_root", "second_parent", "limits_count", "no_end", "empty"])
def test_malformed_asf(tmp_path, case):
    text = tiny_asf()
    lines = text.splitlines()
    name_b = _line_of([s.strip() for s in lines], "name b")
    if case == "duplicate_bone":
        lines[name_b] = "     name a"
        expect = name_b + 1
    elif case == "unknown_in_hierarchy":
        j = _line_of([s.strip() for s in lines], "a b")
        lines[j] = "    a c"
        expect = j + 1
    elif case == "cycle":
        # a hangs off b and b off a: nothing reaches them from the root.
        j = _line_of([s.strip() for s in lines], "root a")
        lines[j] = "    b a"
        expect = _line_of([s.strip() for s in lines], "begin") + 1
    elif case == "bad_dof":
        j = _line_of([s.strip() for s in lines], "dof rx")
        lines[j] = "     dof rq"
        expect = j + 1
    elif case == "abc_length":
        j = _line_of([s.strip() for s in lines], "length 1", 1)
        lines[j] = "     length abc"
        expect = j + 1
    elif case == "missing_root":
        j = _line_of(lines, ":root")
        lines = lines[:j] + lines[j + 5:]
        expect = len(lines)
    elif case == "second_parent":
        j = _line_of([s.strip() for s in lines], "a b")
        lines.insert(j + 1, "    root b")
        expect = j + 2
    elif case == "limits_count":
        j = _line_of([s.strip() for s in lines], "dof rx")
        lines.insert(j + 1, "     limits (-10 10)")
        lines.insert(j + 2, "            (-10 10)")
        expect = j + 2
    elif case == "no_end":
        lines = lines[:-1]
        expect = len(lines)
    elif case == "empty":
        lines, expect = [], 1
    p = tmp_path / "bad.asf"
    p.write_text("\n".join(lines) + "\n")
    _raises_at(read_asf, p, expect)


@pytest.mark.parametrize("case", ["truncated", "short_row", "abc", "no_motion", "bad_channel", "empty",
                                  "zero_frames", "inf"])
def test_malformed_bvh(tmp_path, cmu_dir, case):
    skel = read_asf(cmu_dir / "07" / "07.asf")
    good = tmp_path / "good.bvh"
    write_bvh(good, skel, read_amc(cmu_dir / "07" / "07_01.amc", skel), fps=120)
    lines = good.read_text().splitlines()
    first_row = _line_of(lines, "Frame Time") + 1
    k = first_row + 10
    expect = k + 1
    if case == "truncated":
        lines = lines[:k] + [" ".join(lines[k].split()[:40])]
    elif case == "short_row":
        lines[k] = " ".join(lines[k].split()[:-1])
    elif case == "abc":
        toks = lines[k].split()
        toks[5] = "abc"
        lines[k] = " ".join(toks)
    elif case == "inf":
        toks = lines[k].split()
        toks[5] = "inf"
        lines[k] = " ".join(toks)
    elif case == "no_motion":
        lines = lines[:first_row - 3]
        expect = len(lines)
    elif case == "bad_channel":
        j = _line_of([s.strip() for s in lines], "CHANNELS 3")
        lines[j] = lines[j].replace("Xrotation", "Wrotation")
        expect = j + 1
    elif case == "empty":
        lines, expect = [], 1
    elif case == "zero_frames":
        j = _line_of(lines, "Frames:")
        lines = lines[:j] + ["Frames: 0"] + lines[j + 1:j + 2]
        expect = j + 1
    p = tmp_path / "bad.bvh"
    p.write_text("\n".join(lines) + "\n")
    _raises_at(read_bvh, p, expect)


def test_malformed_trials_csv(tmp_path, cmu_dir):
    (tmp_path / "07").mkdir()
    for name in ("07.asf", "07_01.amc"):
        os.symlink(cmu_dir / "07" / name, tmp_path / "07" / name)
    head = "amc,asf,trial,subject,fps,frames,motion\n"
    ok = "07/07_01.amc,07/07.asf,07_01,07,120,316,walk\n"
    csv = tmp_path / "trials.csv"
    cases = [
        (head + ok + "07/07_01.amc,07/07.asf,07_01b,07,fast,316,walk\n", 3),
        (head + "07/07_09.amc,07/07.asf,07_09,07,120,306,walk\n", 2),
        (head + ok + ok, 3),
        ("amc,trial\n" + "07/07_01.amc,07_01\n", 1),
        (head + "07/07_01.amc,07/07.asf,07_01,07,120,316\n", 2),
    ]
    for text, line in cases:
        csv.write_text(text)
        _raises_at(read_trials_csv, tmp_path, line)
    csv.write_text(head + "07/07_01.amc,07/07.asf,07_01,07,120,300,walk\n")
    (t,) = read_trials_csv(tmp_path)
    with pytest.raises(ParseError, match="316"):
        t.load()


def test_render_positions_need_every_joint(cmu_dir):
    skel = read_asf(cmu_dir / "07" / "07.asf")
    seg = asf_forward(skel, read_amc(cmu_dir / "07" / "07_01.amc", skel))
    assert render_positions(seg).shape == (316, 19, 3)
    del seg.end["ltibia"]
    seg.names.remove("ltibia")
    with pytest.raises(ParseError, match="l_ankle"):
        render_positions(seg, "07_01.amc")
