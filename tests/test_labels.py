"""Left/right labels that hold: the exchange symmetry, the track-level Viterbi, a robust start, a loss mid-walk.

The walks are sampled from the embedded gait model with seeds of their own and
rendered with the held-out body shape (neither is in the database), tracked from
their true first two frames unless a test corrupts them.
"""

import numpy as np
import pytest
from conftest import gait_model_case

from pftrack.evaluation.metrics import per_frame_joint_error
from pftrack.evaluation.sequences import render_validation_sequence
from pftrack.gait.model import load_default_gait_model
from pftrack.gait.sample import sample_walk
from pftrack.pose import BONE_INDEX
from pftrack.render.shapes import default_shapes
from pftrack.track.initialise import swap_left_right
from pftrack.track.labels import consistent_labels, label_variants, relabel
from pftrack.track.tracker import Tracker, TrackerSettings

FPS = 30.0
N_FRAMES = 40


@pytest.fixture(scope="module")
def case():
    return gait_model_case(N_FRAMES, FPS, [4, 2])


def _track(case, masks=None, init=None, **settings):
    db, seq = case
    tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(**settings), seed=0)
    return tr.track(iter(seq.masks if masks is None else masks), seq.truth[:2] if init is None else init)


def _leg_error(states, truth):
    legs = [BONE_INDEX[b] for b in ("l_thigh", "l_shin", "r_thigh", "r_shin")]
    d = np.abs((np.asarray(states)[:, legs] - truth[:, legs] + 180) % 360 - 180)
    return float(np.nanmean(d[2:]))


@pytest.fixture(scope="module")
def clean(case):
    return _track(case)


# -- the symmetry and the Viterbi on hand-made tracks -------------------------------------------

def test_relabel_is_the_design_swap_and_an_involution():
    x = np.arange(16, dtype=float)
    both = relabel(x, legs=True, arms=True)
    # DESIGN.md bone order: torso, head, l/r thigh, l/r shin ... written out by hand, root untouched.
    want = [0, 1, 4, 5, 2, 3, 8, 9, 6, 7, 11, 10, 13, 12, 14, 15]
    np.testing.assert_array_equal(both, np.array(want, float))
    np.testing.assert_array_equal(swap_left_right(x), both)
    np.testing.assert_array_equal(relabel(relabel(x, legs=True), legs=True), x)
    v = label_variants(x)
    assert v.shape == (4, 16) and len({tuple(r) for r in v}) == 4
    # Legs alone: thighs, shins and virtual hips move, nothing else.
    moved = np.flatnonzero(relabel(x, legs=True) != x)
    assert {int(i) for i in moved} == {BONE_INDEX[b] for b in
                                       ("l_thigh", "r_thigh", "l_shin", "r_shin", "v_l_hip", "v_r_hip")}


def _walk_states(n=90, fps=30.0, rng=None):
    walk = sample_walk(load_default_gait_model(), n, fps, rng or np.random.default_rng([7, 1]))
    seq = render_validation_sequence(walk, default_shapes()[0], fps, height_px=100)
    return seq.truth


@pytest.mark.parametrize("cut", [None, 23, 51])
@pytest.mark.parametrize("noise", [0.0, 1.5])
def test_viterbi_undoes_an_exchange_of_the_rest_of_the_track(cut, noise):
    truth = _walk_states()
    rng = np.random.default_rng(3)
    s = truth + rng.normal(0, noise, truth.shape) * (np.arange(16) < 14)
    if cut is not None:
        s[cut:] = relabel(s[cut:], legs=True)
    flip = consistent_labels(s, "legs")
    want = np.zeros(len(s), bool)
    if cut is not None:
        want[cut:] = True
    # A cut at a crossing may be decided a frame early or late (there both labellings agree).
    assert np.sum(flip != want) <= 1
    # The arms swing little: a change of their labels where left and right are alike is harmless,
    # but no frame may end up closer to the exchanged truth.
    arms = consistent_labels(s, "arms")
    fixed = s.copy()
    fixed[arms] = relabel(s[arms], arms=True)
    e = per_frame_joint_error(fixed, truth)
    assert np.mean(per_frame_joint_error(fixed, relabel(truth, arms=True)) < e - 2.0) == 0.0


def test_viterbi_spans_unknown_frames():
    truth = _walk_states()
    s = truth.copy()
    s[40:] = relabel(s[40:], legs=True)
    s[39:42] = np.nan        # the exchange happened inside a gap
    flip = consistent_labels(s, "legs")
    assert flip[42:].all() and not flip[:39].any()


def test_viterbi_at_120_fps_samples_a_30_fps_grid():
    truth = _walk_states(n=240, fps=120.0)
    s = truth + np.random.default_rng(5).normal(0, 1.0, truth.shape) * (np.arange(16) < 14)
    s[130:] = relabel(s[130:], legs=True)
    flip = consistent_labels(s, "legs", fps=120.0)
    want = np.arange(len(s)) >= 130
    assert np.sum(flip != want) <= 4      # one 30 fps sample step


# -- the tracker ------------------------------------------------------------------------------

def test_clean_track_is_not_relabelled(clean, case):
    _, seq = case
    assert clean.labels["start_repairs"] == []
    e = per_frame_joint_error(clean.states, seq.truth)
    e_sw = per_frame_joint_error(clean.states, swap_left_right(seq.truth))
    assert np.mean(e_sw[2:] < e[2:] - 2.0) == 0.0


@pytest.mark.parametrize("arm", ["l_upper_arm", "r_upper_arm"])
def test_start_with_one_arm_flipped_180_tracks_the_legs_as_the_clean_start(case, clean, arm):
    _, seq = case
    init = seq.truth[:2].copy()
    init[:, BONE_INDEX[arm]] = (init[:, BONE_INDEX[arm]] + 360) % 360 - 180   # 180 degrees off
    res = _track(case, init=init)
    assert {r["limb"] for r in res.labels["start_repairs"]} == {arm[:2] + "arm"}
    fixed = res.states[:2, BONE_INDEX[arm]]
    assert np.all(np.abs((fixed - seq.truth[:2, BONE_INDEX[arm]] + 180) % 360 - 180) < 45)
    assert abs(_leg_error(res.states, seq.truth) - _leg_error(clean.states, seq.truth)) <= 1.0


def test_start_repair_off_keeps_the_given_pose(case):
    _, seq = case
    init = seq.truth[:2].copy()
    init[:, BONE_INDEX["r_upper_arm"]] += 180
    res = _track(case, init=init, repair_start=False)
    assert res.labels["start_repairs"] == []
    np.testing.assert_allclose(res.states[:2], init)


@pytest.mark.parametrize("corrupt", ["empty", "noise"])
def test_loss_mid_walk_resumes_with_the_right_labels(case, clean, corrupt):
    _, seq = case
    masks = seq.masks.copy()
    bad = slice(18, 21)
    if corrupt == "empty":
        masks[bad] = 0
    else:
        rng = np.random.default_rng(0)
        masks[bad] = (rng.random(masks[bad].shape) < 0.15).astype(masks.dtype)
    res = _track(case, masks=masks)
    after = slice(24, None)
    e = per_frame_joint_error(res.states[after], seq.truth[after])
    e_sw = per_frame_joint_error(res.states[after], swap_left_right(seq.truth)[after])
    assert np.mean(e_sw < e - 2.0) == 0.0
    assert np.nanmean(e) < np.nanmean(per_frame_joint_error(clean.states[after], seq.truth[after])) + 3.0


def test_the_frame_after_a_reinitialisation_starts_from_it_at_rest(case, clean):
    """A re-initialised pose jumps away from the lost frames before it; the next frame's prediction and
    E_dyn must not extrapolate that jump as a velocity (it threw 39_02/m_coat 20-90 deg off)."""
    _, seq = case
    masks = seq.masks.copy()
    masks[18:21] = (np.random.default_rng(0).random(masks[18:21].shape) < 0.15).astype(masks.dtype)
    seen = {}
    db, _ = case
    # relabel and the limbs' polish off: the states must be the frame loop's own, not the track-level
    # labels' or the limbs' corrections afterwards.
    tr = Tracker(db, seq.bodies["deformable"], TrackerSettings(coast_frames=0, relabel=False, polish=()), seed=0)
    res = tr.track(iter(masks), seq.truth[:2], inspect=lambda t, obj, x0, x: seen.setdefault(t, obj))
    after = [t + 1 for t in range(2, len(masks) - 1) if res.status[t] == "reinit"]
    assert after, res.status                     # the noise frames must have forced a re-initialisation
    for t in after:
        np.testing.assert_array_equal(seen[t].x_prev, res.states[t - 1][:10])
        np.testing.assert_array_equal(seen[t].x_prev2, seen[t].x_prev)


# -- the benchmarks' own logic ------------------------------------------------------------------

def test_identity_overrides_are_typed_and_checked():
    from pftrack.track.overrides import parse_overrides
    from pftrack.errors import PftrackError

    o = parse_overrides(["robust_k=0", "relabel=0", "repair_start=1", "region_size=20"])
    assert o == {"robust_k": 0.0, "relabel": False, "repair_start": True, "region_size": 20}
    with pytest.raises(PftrackError, match="TrackerSettings field"):
        parse_overrides(["no_such_setting=1"])
    # Fields without a scalar default take JSON: the weights (None by default) become a tuple.
    assert parse_overrides(["weights=[60, 1, 0.3]", "couple_arms=true"]) == {
        "weights": (60, 1, 0.3), "couple_arms": True}
    with pytest.raises(PftrackError, match="JSON"):
        parse_overrides(["weights=60,1"])
    with pytest.raises(PftrackError, match="of type int"):
        parse_overrides(["region_size=many"])
    # A field that may be None takes null although its default is a number; one that may not, does not.
    from pftrack.track.tracker import TrackerSettings
    assert TrackerSettings().prior_min_std_arms is not None
    assert parse_overrides(["prior_min_std_arms=null", "dynamics_min_std_shins=None", "prior_min_std_shins=6"]) == {
        "prior_min_std_arms": None, "dynamics_min_std_shins": None, "prior_min_std_shins": 6.0}
    with pytest.raises(PftrackError, match="of type int"):
        parse_overrides(["particles=null"])


def test_labels_benchmark_finds_the_exchanges_on_clean_walks():
    from pftrack.bench.labels import run_labels_benchmark, true_tracks

    tracks = true_tracks([], [], walks=2, fps=30.0, frames=90)
    r = run_labels_benchmark(tracks, noise=(0.0,), cuts=(23, 51), out=lambda m: None)
    assert r["cases"] == {"none": 2, "legs": 4, "arms": 4, "both": 4}
    assert r["found"]["legs_only"] == {"none": 2, "legs": 4}
    assert r["found"]["joint"]["none"] == 2 and r["found"]["joint"]["legs"] == 4
    # Exchanges at crossings where the legs stalled (no jump, a bounce): found too.
    r = run_labels_benchmark(tracks, noise=(0.0,), cuts=(23, 51), stall=2, out=lambda m: None)
    assert r["found"]["legs_only"] == {"none": 2, "legs": 4} and r["found"]["joint"]["legs"] == 4


def test_unseen_shapes_are_outside_the_presets():
    from pftrack.render.shapes import get_shape, unseen_shapes

    presets = {s.name for s in default_shapes()}
    names = [s.name for s in unseen_shapes()]
    assert len(names) == 3 and not presets & set(names)
    assert all(get_shape(n).name == n for n in names)


# -- the arms by their coupling to the legs ------------------------------------------------------

def _swinging_walk(n=120, fps=30.0, seed=0, noise=3.0):
    """(n, 16) states of a hand-made walk: thighs +-20 deg and upper arms +-10 deg in antiphase, noise."""
    rng = np.random.default_rng(seed)
    ph = 2 * np.pi * 1.0 * np.arange(n) / fps                     # one stride per second
    s = np.zeros((n, 16))
    s[:, BONE_INDEX["l_thigh"]], s[:, BONE_INDEX["r_thigh"]] = 20 * np.sin(ph), -20 * np.sin(ph)
    s[:, BONE_INDEX["l_upper_arm"]], s[:, BONE_INDEX["r_upper_arm"]] = -10 * np.sin(ph), 10 * np.sin(ph)
    s[:, BONE_INDEX["l_forearm"]], s[:, BONE_INDEX["r_forearm"]] = 15 - 8 * np.sin(ph), 15 + 8 * np.sin(ph)
    return s + rng.normal(0, noise, s.shape) * (np.arange(16) < 14)


def test_arms_swinging_against_the_legs_keep_their_labels():
    from pftrack.track.labels import joint_labels

    clean = _swinging_walk(noise=0.0)
    thighs = np.abs(clean[:, BONE_INDEX["l_thigh"]] - clean[:, BONE_INDEX["r_thigh"]])
    for seed in range(5):
        legs, arms = joint_labels(_swinging_walk(seed=seed))
        # A lone frame at a crossing of the thighs may go either way: there both labellings agree.
        assert not arms.any() and (thighs[legs] < 10.0).all()


def test_arms_that_traded_labels_for_a_stretch_are_found():
    from pftrack.track.labels import joint_labels

    truth = _walk_states()
    s = truth + np.random.default_rng(1).normal(0, 1.5, truth.shape) * (np.arange(16) < 14)
    s[40:75] = relabel(s[40:75], arms=True)
    legs, arms = joint_labels(s)
    want = np.zeros(len(s), bool)
    want[40:75] = True
    # Near a crossing of the thighs or the arms both labellings cost little: a few frames of slack.
    assert np.sum(arms != want) <= 6 and not legs.any()
    # The start frames keep the given labels even when the coupling disagrees with them.
    s2 = truth + np.random.default_rng(2).normal(0, 1.5, truth.shape) * (np.arange(16) < 14)
    s2[:60] = relabel(s2[:60], arms=True)
    legs2, arms2 = joint_labels(s2, fixed=2)
    assert not arms2[:2].any() and arms2[60:].sum() == 0 and arms2[10:50].all() and not legs2.any()


def test_arm_coupling_is_on_for_the_deformable_model_and_off_for_the_cardboard_one(case):
    db, seq = case
    walk = sample_walk(load_default_gait_model(), 4, FPS, np.random.default_rng(3))
    card = render_validation_sequence(walk, default_shapes()[0], FPS, height_px=200,
                                      kinds=("cardboard",)).bodies["cardboard"]
    assert Tracker(db, seq.bodies["deformable"]).settings.couple_arms is True
    assert Tracker(db, card).settings.couple_arms is False
    assert Tracker(db, card, TrackerSettings(couple_arms=True)).settings.couple_arms is True


# -- legs and arms decided together ---------------------------------------------------------------

def _wrap(a):
    return (a + 180.0) % 360.0 - 180.0


_PAIRS = {"legs": (("l_thigh", "r_thigh"), ("l_shin", "r_shin")),
          "arms": (("l_upper_arm", "r_upper_arm"), ("l_forearm", "r_forearm"))}


def _diffs(x, group):
    """A pose's two left-minus-right limb differences of ``group``, over sqrt(2) (the decisions' scale)."""
    return np.array([_wrap(x[BONE_INDEX[p]] - x[BONE_INDEX[q]]) for p, q in _PAIRS[group]]) / np.sqrt(2)


def _smoothness(x, t, sigma=4.0, cap=25.0, group="legs"):
    """The capped second-difference cost of samples t-2, t-1, t of the relabelled poses ``x``."""
    r = _diffs(x[t], group) - 2 * _diffs(x[t - 1], group) + _diffs(x[t - 2], group)
    return min(float(r @ r) / sigma ** 2, cap)


def _joint_cost(s, legs, arms, legs_switch=15.0, arm_weight=0.5, arms_switch=15.0, scale=200.0):
    """The joint decision's cost of one labelling, written out frame by frame from its docstring."""
    total = 0.0
    x = [relabel(s[t], legs=bool(legs[t]), arms=bool(arms[t])) for t in range(len(s))]
    for t in range(len(s)):
        g = _wrap(x[t][BONE_INDEX["l_thigh"]] - x[t][BONE_INDEX["r_thigh"]])
        a = _wrap(x[t][BONE_INDEX["l_upper_arm"]] - x[t][BONE_INDEX["r_upper_arm"]])
        total += max(0.0, a * g) / scale
        if t >= 1:
            total += legs_switch * (legs[t] != legs[t - 1]) + arms_switch * (arms[t] != arms[t - 1])
        if t >= 2:
            total += _smoothness(x, t) + arm_weight * _smoothness(x, t, group="arms")
    return total


def test_joint_decision_is_the_minimum_over_every_labelling():
    """Brute force over the 4^7 labellings of a short track with labels traded in both groups."""
    import itertools

    from pftrack.track.labels import joint_labels

    for trial in range(6):
        # Noise as large as the swing, so that many labellings are close and the costs' details decide.
        s = _swinging_walk(n=9, seed=trial, noise=12.0)
        s[5:] = relabel(s[5:], legs=bool(trial % 2), arms=trial > 0)
        legs, arms = joint_labels(s, fixed=2, bounce_cost=0.0)
        best = min(_joint_cost(s, (0, 0) + lg, (0, 0) + am)
                   for lg in itertools.product((0, 1), repeat=7) for am in itertools.product((0, 1), repeat=7))
        assert not legs[:2].any() and not arms[:2].any()
        assert _joint_cost(s, legs.astype(int), arms.astype(int)) == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize("legs_cut,arms_cut", [(None, None), (23, None), (None, 51), (51, 51), (23, 60)])
def test_joint_decision_undoes_exchanges_of_either_group(legs_cut, arms_cut):
    from pftrack.track.labels import joint_labels

    truth = _walk_states()
    s = truth + np.random.default_rng(4).normal(0, 1.5, truth.shape) * (np.arange(16) < 14)
    want_l, want_a = np.zeros(len(s), bool), np.zeros(len(s), bool)
    if legs_cut is not None:
        s[legs_cut:] = relabel(s[legs_cut:], legs=True)
        want_l[legs_cut:] = True
    if arms_cut is not None:
        s[arms_cut:] = relabel(s[arms_cut:], arms=True)
        want_a[arms_cut:] = True
    legs, arms = joint_labels(s)
    assert np.sum(legs != want_l) <= 2 and np.sum(arms != want_a) <= 2


def test_joint_decision_at_120_fps_samples_a_30_fps_grid():
    from pftrack.track.labels import joint_labels

    truth = _walk_states(n=240, fps=120.0)
    s = truth + np.random.default_rng(5).normal(0, 1.0, truth.shape) * (np.arange(16) < 14)
    s[130:] = relabel(s[130:], legs=True, arms=True)
    legs, arms = joint_labels(s, fps=120.0)
    want = np.arange(len(s)) >= 130
    assert np.sum(legs != want) <= 4 and np.sum(arms != want) <= 4     # one 30 fps sample step


def test_joint_decision_spans_unknown_frames():
    from pftrack.track.labels import joint_labels

    truth = _walk_states()
    s = truth.copy()
    s[40:] = relabel(s[40:], legs=True)
    s[39:42] = np.nan        # the exchange happened inside a gap
    legs, arms = joint_labels(s)
    assert legs[42:].all() and not legs[:39].any() and not arms.any()


def test_legs_decision_is_the_minimum_over_every_labelling():
    """Brute force over the 2^8 labellings of short, very noisy tracks with the legs exchanged midway."""
    import itertools

    def cost(s, lab, switch=10.0):
        x = [relabel(s[t], legs=bool(lab[t])) for t in range(len(s))]
        return switch * float(np.sum(np.diff(lab) != 0)) + sum(_smoothness(x, t) for t in range(2, len(s)))

    truth = _walk_states()
    for start in (20, 32, 44, 56):
        s = truth[start:start + 10] + np.random.default_rng(start).normal(0, 8.0, (10, 16)) * (np.arange(16) < 14)
        s[6:] = relabel(s[6:], legs=True)
        got = consistent_labels(s, "legs", bounce_cost=0.0).astype(int)
        best = min(cost(s, (0, 0) + lab) for lab in itertools.product((0, 1), repeat=8))
        assert got[:2].sum() == 0 and cost(s, got) == pytest.approx(best, abs=1e-9)


def test_pair_viterbi_is_the_minimum_over_every_state_sequence():
    """The second-order DP both decisions share, on random costs, against brute force."""
    import itertools

    from pftrack.track.labels import _viterbi

    rng = np.random.default_rng(8)
    for m, n in ((2, 7), (4, 5), (3, 6)):
        trip, unary, switch = rng.random((n - 2, m, m, m)), rng.random((n, m)), rng.random((m, m))
        unary[0, 1:] = np.inf                       # a fixed first sample

        def cost(q):
            return (sum(unary[k, q[k]] for k in range(n)) + sum(switch[q[k - 1], q[k]] for k in range(1, n))
                    + sum(trip[k - 2, q[k - 2], q[k - 1], q[k]] for k in range(2, n)))

        best = min(cost(q) for q in itertools.product(range(m), repeat=n))
        got = _viterbi(trip, unary, switch)
        assert got[0] == 0 and cost(tuple(got)) == pytest.approx(best, abs=1e-12)
        # A switch cost of its own per step (steps[k]: from sample k - 1 to k; steps[0] unused).
        steps = rng.random((n, m, m)) * 2.0

        def cost_steps(q):
            return cost(q) - sum(switch[q[k - 1], q[k]] for k in range(1, n)) + sum(
                steps[k, q[k - 1], q[k]] for k in range(1, n))

        best = min(cost_steps(q) for q in itertools.product(range(m), repeat=n))
        got = _viterbi(trip, unary, steps)
        assert cost_steps(tuple(got)) == pytest.approx(best, abs=1e-12)


# -- bounces: legs that met and parted on the same side --------------------------------------------

def _walk(seed, n=100):
    return _walk_states(n=n, rng=np.random.default_rng(seed))


@pytest.mark.parametrize("seed", range(4))
def test_true_walks_have_no_bounce(seed):
    """A walker's thigh difference turns only far from zero: walks of seeds of their own, with noise."""
    from pftrack.track.labels import leg_bounces

    truth = _walk([7, 1, seed])
    for sd in (0.0, 1.5, 3.0):
        s = truth + np.random.default_rng(seed).normal(0, sd, truth.shape) * (np.arange(16) < 14)
        assert len(leg_bounces(s)) == 0


def _crossing_after(truth, frame):
    d = truth[:, BONE_INDEX["l_thigh"]] - truth[:, BONE_INDEX["r_thigh"]]
    after = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1])) + 1
    return int(after[after >= frame][0])


@pytest.mark.parametrize("seed", range(4))
def test_a_stalled_crossing_is_found_and_its_labels_exchanged(seed):
    """The tracker's bounce: the legs held together for four frames at a real crossing, then parted on
    the side they came from (labels exchanged from there). The smoothness cost alone sees no jump."""
    from pftrack.bench.labels import stall_legs
    from pftrack.track.labels import joint_labels, leg_bounces

    truth = _walk([7, 1, seed])
    c = _crossing_after(truth, 35)
    s = truth.copy()
    s[c:] = relabel(s[c:], legs=True)
    s = stall_legs(s, c, 2)
    # The stall: thighs within a degree over c-2 .. c+1, on the side of frame c-3.
    d = s[:, BONE_INDEX["l_thigh"]] - s[:, BONE_INDEX["r_thigh"]]
    assert np.all(np.abs(d[c - 2:c + 2]) <= 1.0) and np.all(np.sign(d[c - 2:c + 2]) == np.sign(d[c - 3]))
    b = leg_bounces(s)
    assert len(b) == 1 and abs(int(b[0]) - c) <= 2
    want = np.arange(len(s)) >= c
    assert np.sum(consistent_labels(s, "legs", bounce_cost=0.0) != want) > 10     # missed without the cue
    assert np.sum(consistent_labels(s, "legs") != want) <= 2
    legs, arms = joint_labels(s)
    assert np.sum(legs != want) <= 2 and arms.sum() <= 2


def test_a_jump_the_smoothness_undid_is_not_exchanged_twice():
    """An exchange cut in near a crossing leaves a small jump that also looks like a turn near zero;
    the bounces are looked for after the smoothness decision, so the labels change once."""
    from pftrack.track.labels import joint_labels, leg_bounces

    truth = _walk([7, 3])
    s = truth.copy()
    s[51:] = relabel(s[51:], legs=True)
    assert len(leg_bounces(s)) == 1                      # the cut itself, seen as a bounce
    want = np.arange(len(s)) >= 51
    for legs in (consistent_labels(s, "legs"), joint_labels(s)[0]):
        assert np.sum(legs != want) <= 2 and np.sum(np.diff(legs.astype(int)) != 0) == 1
