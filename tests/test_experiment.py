"""The validation protocol (`pftrack experiment --quick`) and the paired statistics."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

from pftrack.errors import PftrackError
from pftrack.evaluation import stats
from pftrack.evaluation.protocol import choose_sequences, conditions, per_sequence

from conftest import require_cmu


# -- stats.py against hand-computed cases ------------------------------------------------------

def test_bootstrap_ci_contains_mean_and_is_seeded():
    d = np.array([0.3, -0.1, 0.8, 0.5, 0.2, 1.1, -0.4])
    lo, hi = stats.bootstrap_ci(d, np.random.default_rng(1))
    assert lo < d.mean() < hi
    assert (lo, hi) == stats.bootstrap_ci(d, np.random.default_rng(1))
    assert lo >= d.min() and hi <= d.max()


def test_rank_biserial_hand_cases():
    assert stats.rank_biserial([0.5, 1.0, 2.0]) == 1.0
    assert stats.rank_biserial([-0.5, -1.0, -2.0]) == -1.0
    # |d| ranks 1, 2, 3; positive ranks 1 + 3 = 4, negative 2: (4 - 2) / 6
    assert stats.rank_biserial([1.0, -2.0, 3.0]) == pytest.approx(1 / 3)
    assert stats.rank_biserial([0.0, 1.0]) == 1.0  # zeros dropped
    assert np.isnan(stats.rank_biserial([0.0, 0.0]))


def test_wins_and_paired_comparison():
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    b = np.array([2.0, 2.0, 1.0, 5.0, 6.0])
    assert stats.wins(a, b) == {"a": 3, "b": 1, "ties": 1}
    r = stats.paired_comparison(a, b, np.random.default_rng(0), "A", "B", "m")
    assert r["n"] == 5 and r["mean_diff"] == pytest.approx(-0.2)  # d = (-1, 0, 2, -1, -1)
    assert r["wilcoxon"]["test"] == stats.TEST_NAME
    assert r["wilcoxon"]["n"] == 4  # the tie is dropped
    assert r["wilcoxon"]["p"] == pytest.approx(sps.wilcoxon(a - b).pvalue)
    assert r["ci95"][0] <= r["mean_diff"] <= r["ci95"][1]


def test_wilcoxon_all_zero_is_reported_not_raised():
    w = stats.wilcoxon([0.0, 0.0, 0.0])
    assert np.isnan(w["p"]) and w["n"] == 0 and "zero" in w["note"]


def test_holm():
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    p = stats.holm([0.5, float("nan")])
    assert p[0] == 0.5 and np.isnan(p[1])


def test_choose_sequences_seeded_and_excludes():
    a = choose_sequences(["t1", "t2", "t3"], ["s1", "s2"], 4, seed=3, exclude_trials=["t2"])
    assert a == choose_sequences(["t3", "t1", "t2"], ["s1", "s2"], 4, seed=3, exclude_trials=["t2"])
    assert len(set(a)) == 4 and all(t != "t2" for t, _ in a)


def test_conditions_are_the_eight():
    names = [c["name"] for c in conditions()]
    assert len(set(names)) == 8 and "LD+DM/apf" in names and "GD+CM/optimizer" in names


# -- the quick run -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    mocap = require_cmu()
    from pftrack.cli import main

    out = tmp_path_factory.mktemp("exp")
    assert main(["--quiet", "experiment", "--mocap", str(mocap), "--out", str(out), "--quick",
                 "--jobs", "2"]) == 0
    return out


def test_quick_run_files_and_structure(quick_run):
    out = quick_run
    for f in ("results.json", "results.md", "fig6ab_angles.png", "fig6c_pca.png", "fig6d_conditions.png",
              "box_methods.png", "speed_accuracy.png"):
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left
    r = json.loads((out / "results.json").read_text())
    assert r["format"] == "pftrack-experiment" and r["config"]["quick"] and r["config"]["fps"] == 30
    names = [c["name"] for c in r["conditions"]]
    assert len(names) == 8
    assert len(r["sequences"]) == 3
    trials = [s["trial"] for s in r["sequences"]]
    assert not set(trials) & set(r["config"]["excluded_tuning_trials"])
    # Leave-subject-out over subjects 07 and 35: 3 sequences are 2 + 1, and each database lacks the
    # subject's trials, so it is smaller than the whole.
    subj = r["config"]["trial_subjects"]
    assert r["config"]["holdout"] == "subject" and set(subj.values()) == {"07", "35"}
    assert sorted([s["subject"] for s in r["sequences"]].count(x) for x in ("07", "35")) == [1, 2]
    n_shapes = len(r["config"]["shapes"])
    for s in r["sequences"]:
        assert s["subject"] == subj[s["trial"]] == s["trial"].split("_")[0]
        assert s["db_motions"] == sum(v != s["subject"] for v in subj.values())
        assert 0 < s["db_rows"] < r["config"]["db_rows"]
        assert r["config"]["db_sequences"] == len(subj) * n_shapes
        for x in s["results"].values():
            assert x["jae_relabelled_deg"] <= x["jae_deg"] + 1e-9 and 0 <= x["frames_exchanged"] <= 1
    for s in r["sequences"]:
        assert s["frames"] == len(s["truth_joint_angles"])
        for n in names:
            x = s["results"][n]
            assert len(x["per_frame_joint_error"]) == s["frames"]
            assert x["per_frame_joint_error"][:2] == [0.0, 0.0]  # starts from the truth
            assert x["jae_deg"] == pytest.approx(np.mean(x["per_frame_joint_error"][2:]), abs=1e-3)
            assert 0 <= x["frames_until_failure"] <= s["frames"]
            assert x["s_per_frame"] > 0
            if n.endswith("/apf"):
                assert 0 <= x["calibration"]["within_1sigma"] <= x["calibration"]["within_2sigma"] <= 1
            else:
                assert x["calibration"] is None
    assert {p["method"] for p in r["speed_accuracy"]} == {"apf", "optimizer"}
    text = (out / "results.md").read_text()
    assert "LD+DM/apf" in text and "Wilcoxon" in text
    # The machine and libraries, which the optimizer's figures can depend on (docs/results.md, "Machines").
    from llvmlite import binding
    import scipy
    m = r["config"]["machine"]
    assert m["jit_target"] == binding.get_host_cpu_name() and m["cpus"] >= 1
    assert r["config"]["versions"]["scipy"] == scipy.__version__
    assert f"kernels compiled for {m['jit_target']}" in text and f"scipy {scipy.__version__}" in text


def test_quick_run_statistics_recomputed_from_per_sequence_numbers(quick_run):
    r = json.loads((quick_run / "results.json").read_text())
    comps = [c for c in r["statistics"] if c["metric"] == "jae_deg"]
    assert len(comps) == 8
    for c in comps:
        a = np.array([s["results"][c["a"]]["jae_deg"] for s in r["sequences"]])
        b = np.array([s["results"][c["b"]]["jae_deg"] for s in r["sequences"]])
        d = a - b
        assert c["n"] == len(d) == 3
        assert c["mean_diff"] == pytest.approx(d.mean())
        assert c["differences"] == pytest.approx(d.tolist())
        assert c["ci95"][0] <= c["mean_diff"] <= c["ci95"][1]
        nz = d[d != 0]
        assert c["wilcoxon"]["n"] == len(nz)
        if len(nz):
            assert c["wilcoxon"]["p"] == pytest.approx(sps.wilcoxon(d).pvalue)
        assert c["wins"]["a"] == int((a < b).sum()) and c["wins"]["b"] == int((b < a).sum())
        assert c["rank_biserial"] == pytest.approx(stats.rank_biserial(d), nan_ok=True)
    # and the module helper reads the same numbers
    assert per_sequence(r, "LD+DM/apf", "jae_deg").tolist() == pytest.approx(
        [s["results"]["LD+DM/apf"]["jae_deg"] for s in r["sequences"]])


def test_compare_command_prints_table(quick_run, capsys):
    from pftrack.cli import main

    assert main(["compare", "--results", str(quick_run / "results.json")]) == 0
    o = capsys.readouterr().out
    assert "LD+DM/apf" in o and stats.TEST_NAME in o and "(n=" in o


def test_compare_write_report_regenerates_the_run_report(quick_run, tmp_path):
    """results.md is a function of results.json: rewriting it from the file gives the run's own text."""
    import shutil

    from pftrack.cli import main

    d = tmp_path / "copy"
    d.mkdir()
    shutil.copy(quick_run / "results.json", d / "results.json")
    assert main(["--quiet", "compare", "--results", str(d / "results.json"), "--write-report"]) == 0
    assert (d / "results.md").read_text() == (quick_run / "results.md").read_text()
    assert sorted(p.name for p in d.glob("*.png")) == sorted(p.name for p in quick_run.glob("*.png"))


def test_compare_missing_file_is_one_line_error(tmp_path, capsys):
    from pftrack.cli import main

    assert main(["compare", "--results", str(tmp_path / "nope.json")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pftrack: error:") and len(err.strip().splitlines()) <= 2


def test_swap_table_separates_label_swaps_from_tracking_errors():
    """A track equal to the truth with left and right exchanged is all exchange; a noisy one is none."""
    from pftrack.evaluation.swaps import swap_table

    truth = _walk_truth(30)
    noisy = truth + 1.0
    res = {"sequences": [{"truth_joint_angles": truth.tolist(),
                          "results": {"A": {"joint_angles": _exchanged(truth).tolist()},
                                      "B": {"joint_angles": noisy.tolist()}}}]}
    tab = swap_table(res)
    expect = np.abs(_exchanged(truth) - truth)[2:].mean()
    assert tab["A"]["jae_deg"] == pytest.approx(expect) and tab["A"]["jae_relabelled_deg"] == pytest.approx(0.0)
    assert tab["B"]["jae_deg"] == pytest.approx(1.0) and tab["B"]["jae_relabelled_deg"] == pytest.approx(1.0)
    assert tab["B"]["frames_exchanged"] == 0.0 and 0.5 < tab["A"]["frames_exchanged"] <= 1.0
    assert tab["A"]["sequences_exchanged"] == 1 and tab["B"]["sequences_exchanged"] == 0


# -- left/right labels: the three figures (DESIGN.md) ------------------------------------------

def _walk_truth(n: int) -> np.ndarray:
    """(n, 10) joint angles whose left and right legs and arms swing in opposite phase."""
    t = np.arange(n)
    truth = np.zeros((n, 10))
    truth[:, 0] = 5.0
    truth[:, 2], truth[:, 4] = 25 * np.sin(t / 5.0), -25 * np.sin(t / 5.0)        # thighs
    truth[:, 3], truth[:, 5] = -20 + 10 * np.cos(t / 5.0), -20 - 10 * np.cos(t / 5.0)  # shins
    truth[:, 6], truth[:, 8] = -15 * np.sin(t / 5.0), 15 * np.sin(t / 5.0)        # upper arms
    return truth


def _exchanged(a: np.ndarray) -> np.ndarray:
    """Left and right exchanged by hand (thighs, shins, upper arms, forearms)."""
    b = a.copy()
    b[:, [2, 3, 4, 5, 6, 7, 8, 9]] = a[:, [4, 5, 2, 3, 8, 9, 6, 7]]
    return b


def test_label_errors_hand_cases():
    from pftrack.evaluation.metrics import label_errors

    # Two frames: thighs +-20 deg (exchanging them costs 2 * 40 / 10 = 8 deg per frame).
    truth = np.zeros((2, 10))
    truth[:, 2], truth[:, 4] = 20.0, -20.0
    same = label_errors(truth, truth)
    assert (same.jae_deg, same.jae_relabelled_deg, same.frames_exchanged) == (0.0, 0.0, 0.0)
    ex = label_errors(_exchanged(truth), truth)
    assert ex.jae_deg == pytest.approx(8.0) and ex.jae_relabelled_deg == 0.0 and ex.frames_exchanged == 1.0
    assert ex.per_frame.tolist() == pytest.approx([8.0, 8.0]) and ex.per_frame_exchanged.tolist() == [0.0, 0.0]
    # Exchanged in the second of the two frames only: 4 deg either way, half the frames exchanged.
    half = label_errors(np.stack([truth[0], _exchanged(truth)[1]]), truth)
    assert (half.jae_deg, half.jae_relabelled_deg, half.frames_exchanged) == (4.0, 4.0, 0.5)
    # The 2 deg margin: thighs 5 and 4 against a truth of 4 and 5 are 0.2 deg as labelled and 0 deg
    # exchanged, closer by less than the margin, so the frame is not exchanged.
    near = np.zeros((1, 10))
    near[0, 2], near[0, 4] = 4.0, 5.0
    est = near.copy()
    est[0, 2], est[0, 4] = 5.0, 4.0
    assert label_errors(est, near).frames_exchanged == 0.0
    # Thighs -20 and 7 against a truth of 4 and -20: as labelled (24 + 27) / 10 = 5.1 deg, exchanged
    # (0 + 3) / 10 = 0.3 deg.
    far = np.zeros((1, 10))
    far[0, 2], far[0, 4] = 4.0, -20.0
    est = np.zeros((1, 10))
    est[0, 2], est[0, 4] = -20.0, 7.0
    f = label_errors(est, far)
    assert f.jae_deg == pytest.approx(5.1) and f.jae_relabelled_deg == pytest.approx(0.3)
    assert f.frames_exchanged == 1.0


def test_label_errors_whole_track_relabelling_and_unknown_frames():
    """The relabelled error is one labelling of the whole track, not the per-frame minimum."""
    from pftrack.evaluation.metrics import label_errors

    truth = _walk_truth(40)
    est = truth.copy()
    est[20:] = _exchanged(truth)[20:]                 # the labels change halfway
    lab = label_errors(est, truth)
    e = np.abs(est - truth).mean(1)
    e_x = np.abs(est - _exchanged(truth)).mean(1)
    assert lab.jae_deg == pytest.approx(e.mean())
    assert lab.jae_relabelled_deg == pytest.approx(min(e.mean(), e_x.mean()))
    assert lab.jae_relabelled_deg > 1.0                  # the per-frame minimum would be 0
    assert lab.frames_exchanged == pytest.approx(np.mean(e_x < e - 2.0))
    assert 0.4 <= lab.frames_exchanged <= 0.5        # the second half, less the frames where legs cross
    est[3] = np.nan                                   # an unknown frame counts in none of the three
    lab2 = label_errors(est, truth)
    keep = np.arange(40) != 3
    assert lab2.jae_deg == pytest.approx(e[keep].mean())
    assert lab2.frames_exchanged == pytest.approx(np.mean((e_x < e - 2.0)[keep]))
    assert np.isnan(label_errors(np.full((2, 10), np.nan), truth[:2]).jae_relabelled_deg)


# -- leave-subject-out -------------------------------------------------------------------------

def test_choose_sequences_by_subject_is_balanced_seeded_and_excludes():
    from pftrack.errors import PftrackError
    from pftrack.evaluation.protocol import choose_sequences_by_subject

    subj = {"a_1": "a", "a_2": "a", "a_3": "a", "b_1": "b", "b_2": "b", "c_1": "c"}
    shapes = ["s1", "s2"]
    got = choose_sequences_by_subject(subj, shapes, 5, seed=1, exclude_trials=["a_1"])
    assert got == choose_sequences_by_subject(dict(reversed(subj.items())), shapes, 5, seed=1,
                                              exclude_trials=["a_1"])
    assert len(set(got)) == 5 and all(t != "a_1" for t, _ in got)
    counts = sorted(sum(subj[t] == s for t, _ in got) for s in "abc")
    assert counts == [1, 2, 2]
    # c has only 2 candidates: 7 sequences are 3 + 2 + 2 whatever the seed; 6 are 2 + 2 + 2.
    for seed in range(5):
        got7 = choose_sequences_by_subject(subj, shapes, 7, seed=seed)
        assert sorted(sum(subj[t] == s for t, _ in got7) for s in "abc") == [2, 2, 3]
        got6 = choose_sequences_by_subject(subj, shapes, 6, seed=seed)
        assert [sum(subj[t] == s for t, _ in got6) for s in "abc"] == [2, 2, 2]
    with pytest.raises(PftrackError, match="two subjects"):
        choose_sequences_by_subject({"a_1": "a", "a_2": "a"}, shapes, 2, seed=0)
    with pytest.raises(PftrackError, match="only 12"):
        choose_sequences_by_subject(subj, shapes, 13, seed=0)


def _fake_db(path, trials: dict, shapes, frames: int = 12):
    """A small database on disk with one sequence per (trial, shape); smooth made-up poses."""
    from pftrack.database import MotionDatabase, SequenceInfo

    seqs, angles, k = [], [], 0
    for m in trials:
        for sh in shapes:
            t = np.arange(frames) + 3 * k
            a = np.zeros((frames, 14))
            a[:, 2], a[:, 4] = 20 * np.sin(t / 4.0), -20 * np.sin(t / 4.0)
            a[:, 3], a[:, 5] = -10 + 5 * np.cos(t / 4.0), -10 - 5 * np.cos(t / 4.0)
            a += 0.1 * np.random.default_rng(k).standard_normal(a.shape)
            angles.append(a)
            seqs.append(SequenceInfo(f"{m}/{sh}", m, sh, 30.0, k * frames, frames))
            k += 1
    n = k * frames
    db = MotionDatabase(np.concatenate(angles).astype(np.float32), np.zeros((n, 2), np.float32),
                        np.zeros((n, 150), np.float32), np.repeat(np.arange(k), frames).astype(np.int32),
                        np.tile(np.arange(frames), k).astype(np.int32), np.ones((k, 14), np.float32),
                        seqs, 30.0, {})
    db.save(path)
    return db


@pytest.fixture()
def fake_protocol(tmp_path, monkeypatch):
    """run_experiment on a fake database of subjects a, b, c with the tracking replaced by a stub that
    records the database each track got and returns the truth, exchanged from frame 4 on."""
    from types import SimpleNamespace

    from pftrack.evaluation import protocol
    from pftrack.evaluation.metrics import label_errors
    from pftrack.evaluation.sequences import RenderedSequence
    from pftrack.render.shapes import default_shapes

    subj = {"a_1": "a", "a_2": "a", "b_1": "b", "b_2": "b", "b_3": "b", "c_1": "c"}
    shapes = [s.name for s in default_shapes()[:2]]
    # The database holds a trial the run does not use (as the 120 fps run's holds the 30 fps trials).
    # It also holds an unseen body, which the run must drop (only the first N presets are the database's).
    _fake_db(tmp_path / "db.npz", {**subj, "d_1": "d"}, shapes + ["unseen_f_broad"])
    truth = np.zeros((12, 16))
    truth[:, :10] = _walk_truth(12)
    seen, db_shapes = [], []

    def sequence(task):
        return RenderedSequence(name=f"{task['trial']}/{task['shape']}", motion=task["trial"], shape=task["shape"],
                                fps=30.0, masks=np.zeros((12, 4, 4), np.uint8), truth=truth,
                                joints=np.zeros((12, 15, 2)))

    def track_one(db, seq, settings, seed, model_kind, global_model=None):
        seen.append((seq.motion, list(db.motions)))
        db_shapes.append((seq.shape, {x.shape for x in db.sequences}))
        est = truth.copy()
        est[4:, :10] = _exchanged(truth[:, :10])[4:]
        return {**label_errors(est[2:], truth[2:]).figures(), "vae_deg": 0.0, "frames_until_failure": 12,
                "s_per_frame": 0.01, "per_frame_joint_error": [0.0] * 12, "per_frame_virtual_error": [0.0] * 12,
                "joint_angles": protocol._round(est[:, :10], 2), "status_counts": {"ok": 10, "relabel": 2},
                "calibration": None}

    monkeypatch.setattr(protocol, "eligible_trials",
                        lambda mocap, fps: [SimpleNamespace(trial=t, subject=s) for t, s in subj.items()])
    monkeypatch.setattr(protocol, "_sequence", sequence)
    monkeypatch.setattr(protocol, "_track_one", track_one)

    def run(holdout, out="exp", conditions=None, **kw):
        seen.clear()
        db_shapes.clear()
        cfg = protocol.ExperimentConfig(mocap=[str(tmp_path / "m1"), str(tmp_path / "m2")], n_sequences=5,
                                        n_shapes=2, db=str(tmp_path / "db.npz"), apf_budgets=[[8, 1]],
                                        optimizer_budgets=[8], speed_sequences=1, holdout=holdout,
                                        exclude_tuning=False, conditions=conditions, **kw)
        protocol.run_experiment(cfg, tmp_path / out, log=lambda m: None)
        return json.loads((tmp_path / out / "results.json").read_text()), list(seen)

    return SimpleNamespace(run=run, subjects=subj, dir=tmp_path, db_shapes=db_shapes, shapes=shapes)


def test_unseen_validation_shapes_are_never_in_the_database(fake_protocol):
    from pftrack.evaluation.report import render_markdown
    from pftrack.render.shapes import unseen_shapes

    unseen = {s.name for s in unseen_shapes()}
    r, seen = fake_protocol.run("subject", out="exp_unseen", validation_shapes="unseen")
    tracked = {s["shape"] for s in r["sequences"]}
    assert tracked <= unseen and len(tracked) > 1
    assert fake_protocol.db_shapes and all(
        shape in unseen and in_db == set(fake_protocol.shapes) for shape, in_db in fake_protocol.db_shapes)
    assert r["config"]["shapes"] == fake_protocol.shapes and set(r["config"]["tracked_shapes"]) == unseen
    assert "bodies outside the database" in render_markdown(r)
    # The default tracks the database's own shapes, from which the unseen one was dropped too.
    r, _ = fake_protocol.run("subject", out="exp_seen")
    assert {s["shape"] for s in r["sequences"]} <= set(fake_protocol.shapes)
    assert all(in_db == set(fake_protocol.shapes) for _, in_db in fake_protocol.db_shapes)
    with pytest.raises(PftrackError, match="validation shapes"):
        fake_protocol.run("subject", out="exp_bad", validation_shapes="others")


def test_subject_holdout_never_puts_the_subjects_trials_in_the_database(fake_protocol):
    subj = fake_protocol.subjects
    r, seen = fake_protocol.run("subject")
    assert r["config"]["holdout"] == "subject" and r["config"]["trial_subjects"] == subj
    assert len(seen) == 5 * 8 + 2                       # 8 conditions per sequence, 2 budgets
    for trial, motions in seen:
        assert motions and not {m for m in motions if subj[m] == subj[trial]}, (trial, motions)
        assert set(motions) == {m for m in subj if subj[m] != subj[trial]}
    chosen = [s["subject"] for s in r["sequences"]]
    assert sorted(chosen.count(x) for x in "abc") == [1, 2, 2]
    for s in r["sequences"]:
        assert s["subject"] == subj[s["trial"]]
        kept = [m for m in subj if subj[m] != s["subject"]]
        assert s["db_motions"] == len(kept) and s["db_rows"] == len(kept) * 2 * 12


def test_a_run_of_some_conditions_tracks_and_compares_only_those(fake_protocol):
    from pftrack.evaluation.figures import write_figures

    want = ["LD+DM/apf", "LD+DM/optimizer"]
    r, seen = fake_protocol.run("trial", out="exp_some", conditions=want)
    assert len(seen) == 5 * 2 + 2
    assert [c["name"] for c in r["conditions"]] == want
    assert all(set(s["results"]) == set(want) for s in r["sequences"])
    pairs = {(c["a"], c["b"]) for c in r["statistics"]}
    assert pairs and all(a in want and b in want for a, b in pairs)
    names = {p.name for p in write_figures(r, fake_protocol.dir / "exp_some")}
    assert "fig6d_conditions.png" not in names and "box_methods.png" in names
    with pytest.raises(PftrackError, match="unknown condition"):
        fake_protocol.run("trial", out="exp_bad", conditions=["LD+XX/apf"])


def test_trial_holdout_removes_only_the_trial(fake_protocol):
    subj = fake_protocol.subjects
    r, seen = fake_protocol.run("trial")
    assert r["config"]["holdout"] == "trial"
    for trial, motions in seen:
        assert set(motions) == set(subj) - {trial}
    for s in r["sequences"]:
        assert s["db_rows"] == (len(subj) - 1) * 2 * 12


def test_results_carry_the_three_figures_and_statuses(fake_protocol):
    r, _ = fake_protocol.run("subject")
    for s in r["sequences"]:
        x = s["results"]["LD+DM/apf"]
        # Frames 2-11 scored, exchanged from 4: 8 of 10; relabelled, only frames 2 and 3 are wrong.
        assert x["frames_exchanged"] == pytest.approx(8 / 10)
        assert 0 < x["jae_relabelled_deg"] < x["jae_deg"] / 4
    d = r["summary"]["LD+DM/apf"]
    assert d["frames_exchanged_mean"] == pytest.approx(0.8) and d["sequences_exchanged"] == 5
    assert d["status_counts"] == {"ok": 50, "relabel": 10}
    assert {c["metric"] for c in r["statistics"]} >= {"jae_deg", "jae_relabelled_deg", "frames_exchanged"}
    from pftrack.evaluation.report import render_markdown

    text = render_markdown(r)
    assert "best left/right labelling" in text and "80 % (5 of 5)" in text and "relabel 10" in text
    assert "leave-subject-out" in text
    assert all(f"| {s['name']} | {s['subject']} | 12 |" in text for s in r["sequences"])


def test_old_results_without_the_new_keys_still_report(fake_protocol, capsys):
    """A results.json written before holdout and the left/right figures: recomputed from the angles."""
    from pftrack.cli import main
    from pftrack.evaluation.protocol import load_results

    r, _ = fake_protocol.run("trial")
    old = json.loads(json.dumps(r))
    old["config"]["mocap"] = old["config"]["mocap"][0]          # one folder, as a string
    for k in ("holdout", "trial_subjects", "versions"):
        del old["config"][k]
    old["config"]["machine"] = {k: old["config"]["machine"][k] for k in ("cpus", "platform", "python")}
    for s in old["sequences"]:
        del s["subject"], s["db_motions"]
        for x in s["results"].values():
            del x["jae_relabelled_deg"], x["frames_exchanged"]
    for d in old["summary"].values():
        for k in [k for k in d if "relabelled" in k or "exchanged" in k]:
            del d[k]
    old["statistics"] = [c for c in old["statistics"] if c["metric"] not in ("jae_relabelled_deg", "frames_exchanged")]
    path = fake_protocol.dir / "old" / "results.json"
    path.parent.mkdir()
    path.write_text(json.dumps(old))
    back = load_results(path)
    for s_new, s_old in zip(r["sequences"], back["sequences"]):
        for n, x in s_new["results"].items():
            assert s_old["results"][n]["jae_relabelled_deg"] == pytest.approx(x["jae_relabelled_deg"], abs=0.01)
            assert s_old["results"][n]["frames_exchanged"] == pytest.approx(x["frames_exchanged"])
    assert back["summary"]["LD+DM/apf"]["sequences_exchanged"] == 5
    rel = [c for c in back["statistics"] if c["metric"] == "jae_relabelled_deg"]
    assert len(rel) == 8
    assert main(["compare", "--results", str(path), "--metric", "jae_relabelled_deg", "frames_exchanged"]) == 0
    o = capsys.readouterr().out
    assert "jae_relabelled_deg" in o and "frames_exchanged" in o and "trial held out" in o
    assert main(["--quiet", "compare", "--results", str(path), "--write-report"]) == 0
    text = (path.parent / "results.md").read_text()
    assert "without its trial" in text and "80 % (5 of 5)" in text and "kernels compiled for" not in text


# -- the command line --------------------------------------------------------------------------

def test_experiment_parses_several_mocap_folders_and_holdout(tmp_path):
    from pftrack.cli import build_parser
    from pftrack.evaluation.experiment_cli import config_from_args

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    args = build_parser().parse_args(["experiment", "--mocap", str(a), str(b), "--out", "o", "--holdout", "trial"])
    assert args.mocap == [str(a), str(b)] and args.holdout == "trial"
    cfg = config_from_args(args)
    assert cfg.mocap == [str(a), str(b)] and cfg.holdout == "trial"
    args = build_parser().parse_args(["experiment", "--mocap", str(a), "--out", "o", "--quick"])
    assert args.holdout == "subject" and config_from_args(args).holdout == "subject"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["experiment", "--mocap", str(a), "--out", "o", "--holdout", "shape"])


def test_experiment_refuses_a_trial_name_in_two_folders(tmp_path, capsys):
    from pftrack.cli import main

    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "07_01.bvh").write_text("")
    assert main(["experiment", "--mocap", str(tmp_path / "a"), str(tmp_path / "b"), "--out",
                 str(tmp_path / "o"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert "07_01" in err and "unique" in err and len(err.strip().splitlines()) == 1


def test_evaluate_reports_the_three_figures(tmp_path, capsys):
    from pftrack.api import evaluate_tables
    from pftrack.cli import main
    from pftrack.posesio import PoseTable, write_poses_csv

    n = 10
    truth = np.zeros((n, 14))
    truth[:, 2], truth[:, 4] = 20.0, -20.0
    pred = truth.copy()
    pred[6:, 2], pred[6:, 4] = -20.0, 20.0                  # exchanged in the last 4 frames
    tabs = [PoseTable(frame=np.arange(n), time_s=np.arange(n) / 30.0, angles=a, joints=np.zeros((n, 15, 2)))
            for a in (pred, truth)]
    r = evaluate_tables(*tabs)
    assert r["joint_angle_error_deg"] == pytest.approx(8.0 * 4 / 10)
    assert r["joint_angle_error_relabelled_deg"] == pytest.approx(8.0 * 4 / 10)   # 4 of 10 frames: keep labels
    assert r["frames_exchanged"] == pytest.approx(0.4)
    assert r["per_frame"][9]["joint_exchanged_deg"] == 0.0 and r["per_frame"][0]["joint_exchanged_deg"] == 8.0
    write_poses_csv(tmp_path / "pred.csv", tabs[0])
    write_poses_csv(tmp_path / "truth.csv", tabs[1])
    assert main(["evaluate", "--pred", str(tmp_path / "pred.csv"), "--truth", str(tmp_path / "truth.csv"),
                 "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["frames_exchanged"] == pytest.approx(0.4) and j["joint_angle_error_relabelled_deg"] == pytest.approx(3.2)
    assert main(["evaluate", "--pred", str(tmp_path / "pred.csv"), "--truth", str(tmp_path / "truth.csv")]) == 0
    o = capsys.readouterr().out
    assert "frames exchanged: 40 %" in o and "3.20 deg" in o and "not joints" in o


def test_bone_table_is_each_joint_angles_mean_error():
    from pftrack.evaluation.swaps import bone_table

    truth = np.zeros((6, 10))
    est = truth.copy()
    est[:, 2] = 3.0                 # l_thigh 3 degrees off in every frame
    est[:2, 6] = 50.0               # the two given frames do not count
    est[2:, 6] = [170, -170, 0, 0]  # wrapped: 170 and 10 degrees
    r = {"sequences": [{"truth_joint_angles": truth.tolist(),
                        "results": {"LD+DM/apf": {"joint_angles": est.tolist()}}}]}
    d = bone_table(r)["LD+DM/apf"]
    assert d["l_thigh"] == pytest.approx(3.0) and d["torso"] == 0.0
    assert d["l_upper_arm"] == pytest.approx((170 + 170) / 4)


# -- the seeds bench (pftrack.bench.seeds) -------------------------------------------------------

def test_seeds_bench_tracks_the_runs_sequences_against_the_same_databases(fake_protocol):
    """With a tracker that ignores its seed, every seed gives back the run's own figure, and each
    track sees the database the run's track of that sequence saw (its subject's trials removed)."""
    from pftrack.bench.seeds import format_seeds, run_seeds

    r, seen_run = fake_protocol.run("subject", conditions=["LD+DM/apf", "LD+DM/optimizer"])
    runs_db = {m: dbm for m, dbm in seen_run}                  # motion -> the database its tracks saw
    path = fake_protocol.dir / "exp" / "results.json"
    from pftrack.evaluation import protocol
    seen = []
    real = protocol._track_one

    def recording(db, seq, settings, seed, model_kind, global_model=None):
        seen.append((seq.motion, list(db.motions), seed))
        return real(db, seq, settings, seed, model_kind, global_model)

    protocol._track_one = recording
    try:
        s = run_seeds(path, seeds=[3, 5], jobs=1)
    finally:
        protocol._track_one = real
    assert len(seen) == 2 * len(r["sequences"]) and {x[2] for x in seen} == {3, 5}
    for motion, dbm, _ in seen:
        assert dbm == runs_db[motion]
        assert not [m for m in dbm if fake_protocol.subjects[m] == fake_protocol.subjects[motion]]
    for row, seq in zip(s["sequences"], r["sequences"]):
        assert row["mean"] == pytest.approx(seq["results"]["LD+DM/apf"]["jae_deg"]) and row["sd"] == 0.0
        # the three figures of DESIGN.md, each the run's own
        assert row["mean_relabelled"] == pytest.approx(seq["results"]["LD+DM/apf"]["jae_relabelled_deg"])
        assert row["mean_exchanged"] == pytest.approx(seq["results"]["LD+DM/apf"]["frames_exchanged"])
    assert s["other"] == "LD+DM/optimizer" and s["comparison"]["mean_diff"] == pytest.approx(0.0)
    assert "seeds' mean" in format_seeds(s) and "frames exchanged" in format_seeds(s)


def test_seeds_bench_summary_by_hand():
    from pftrack.bench.seeds import summarise_seeds

    results = {"sequences": [{"name": f"s{i}", "results": {"A/apf": {"jae_deg": 1.0 + i},
                                                          "A/optimizer": {"jae_deg": 2.0}}} for i in range(3)]}
    errors = np.array([[1.0, 3.0], [2.0, 2.0], [4.0, 8.0]])
    s = summarise_seeds(results, "A/apf", [0, 1], errors, "A/optimizer")
    assert [r["mean"] for r in s["sequences"]] == [2.0, 2.0, 6.0]
    assert s["sequences"][0]["sd"] == pytest.approx(np.sqrt(2.0)) and s["sequences"][2]["max"] == 8.0
    assert s["per_seed_mean"] == pytest.approx([7.0 / 3.0, 13.0 / 3.0]) and s["seeds_mean"] == pytest.approx(10.0 / 3.0)
    assert s["comparison"]["mean_diff"] == pytest.approx(10.0 / 3.0 - 2.0) and s["comparison"]["wins"]["b"] == 1
    assert "seeds_mean_relabelled" not in s          # the three figures only when given
    ex = np.array([[0.0, 0.5], [0.0, 0.0], [0.1, 0.0]])
    s = summarise_seeds(results, "A/apf", [0, 1], errors, "A/optimizer", relabelled=errors - ex, exchanged=ex)
    assert s["sequences"][0]["mean_relabelled"] == pytest.approx(1.75) and s["sequences"][2]["mean_exchanged"] == pytest.approx(0.05)
    assert s["frames_exchanged_mean"] == pytest.approx(0.1) and s["frames_exchanged_max"] == 0.5
    assert s["seeds_mean_relabelled"] == pytest.approx((errors - ex).mean())


def test_seeds_bench_needs_the_runs_database(fake_protocol, capsys):
    from pftrack.bench.seeds import main

    fake_protocol.run("trial")
    path = fake_protocol.dir / "exp" / "results.json"
    r = json.loads(path.read_text())
    r["config"]["db"] = str(fake_protocol.dir / "gone.npz")
    path.write_text(json.dumps(r))
    assert main([str(path), "--seeds", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gone.npz" in err[0] and "--db" in err[0]
    assert main([str(path), "--condition", "XX/apf"]) == 2
    assert "XX/apf" in capsys.readouterr().err


def test_tuning_summary_by_seed_by_hand():
    from pftrack.evaluation.tuning import _summary

    rows = [{"seed": k, "jae": j, "jae_relabelled": j - 0.5, "frames_exchanged": 0.0, "s_per_frame": 0.01 * (k + 1)}
            for k, js in ((0, (1.0, 3.0)), (2, (5.0, 9.0))) for j in js]
    s = _summary(rows)
    assert s["mean_jae_per_seed"] == {"0": 2.0, "2": 7.0} and s["mean_jae"] == pytest.approx(4.5)
    assert s["mean_jae_relabelled"] == pytest.approx(4.0) and s["mean_s_per_frame"] == pytest.approx(0.02)


def test_tuning_databases_hold_out_the_trial_the_subject_and_the_body(tmp_path):
    from types import SimpleNamespace

    from pftrack.evaluation.tuning import held_out_database

    subj = {"a_1": "a", "a_2": "a", "b_1": "b"}
    db = _fake_db(tmp_path / "db.npz", subj, ["s1", "s2", "s3"])
    seq = SimpleNamespace(motion="a_1", subject="a", shape="s2")
    pairs = lambda d: {(s.motion, s.shape) for s in d.sequences}   # noqa: E731
    every = {(m, s) for m in subj for s in ("s1", "s2", "s3")}
    assert pairs(held_out_database(db, seq, "trial", subj)) == {p for p in every if p[0] != "a_1"}
    assert pairs(held_out_database(db, seq, "subject", subj)) == {p for p in every if p[0] == "b_1"}
    assert pairs(held_out_database(db, seq, "trial+shape", subj)) == {
        p for p in every if p[0] != "a_1" and p[1] != "s2"}
    d = held_out_database(db, seq, "subject+shape", subj)
    assert pairs(d) == {("b_1", "s1"), ("b_1", "s3")} and len(d) == 2 * 12
    with pytest.raises(PftrackError, match="holdout"):
        held_out_database(db, seq, "shape", subj)
