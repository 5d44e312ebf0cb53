"""The validation protocol (`pftrack experiment --quick`) and the paired statistics."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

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
    """A track equal to the truth with left and right exchanged is all swap; a noisy one is none."""
    from pftrack.evaluation.swaps import swap_table

    t = np.arange(30)
    truth = np.zeros((30, 10))
    truth[:, 2] = 25 * np.sin(t / 5.0)          # l_thigh
    truth[:, 4] = -25 * np.sin(t / 5.0)         # r_thigh, opposite phase
    truth[:, 3], truth[:, 5] = -20 + 10 * np.cos(t / 5.0), -20 - 10 * np.cos(t / 5.0)
    swapped = truth.copy()
    swapped[:, [2, 3, 4, 5]] = truth[:, [4, 5, 2, 3]]
    noisy = truth + 1.0
    res = {"sequences": [{"truth_joint_angles": truth.tolist(),
                          "results": {"A": {"joint_angles": swapped.tolist()},
                                      "B": {"joint_angles": noisy.tolist()}}}]}
    tab = swap_table(res)
    expect = np.abs(swapped - truth)[2:].mean()
    assert tab["A"]["jae_deg"] == pytest.approx(expect) and tab["A"]["jae_up_to_swap_deg"] == pytest.approx(0.0)
    assert tab["B"]["jae_deg"] == pytest.approx(1.0) and tab["B"]["jae_up_to_swap_deg"] == pytest.approx(1.0)
    assert tab["B"]["swapped_frames"] == 0.0 and 0.5 < tab["A"]["swapped_frames"] <= 1.0
