"""The partitioned annealed search: diffusion from the particles, stage isolation, compass refinement.

References are independent of the code under test: NumPy's ``np.cov`` for the diffusion covariance, the
known minimum of a quadratic for the searches, and the set of first-layer particles for what a stage may move.
"""

import numpy as np
import pytest

from pftrack.errors import PftrackError
from pftrack.pose import N_DOF
from pftrack.track.compass import compass_refine_many
from pftrack.track.partitioned import (PARTITIONS, _refine, anchored_start, compass_refine,
                                       particle_diffusion, partitioned_search)


def quadratic(target, scale):
    def f(states):
        d = (np.atleast_2d(states) - target) / scale
        return 0.5 * np.sum(d * d, axis=1)
    return f


TARGET = np.r_[np.linspace(-20, 20, 14), 55.0, 80.0]
SCALE = np.r_[np.full(14, 2.0), 1.0, 1.0]


def test_partitions_cover_every_dof_once():
    dofs = np.concatenate([PARTITIONS[k] for k in PARTITIONS])
    assert sorted(dofs.tolist()) == list(range(N_DOF))


def test_particle_diffusion_is_the_shrunk_sample_covariance_plus_the_floor():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, N_DOF)) * 3.0
    x[:, 2] += 0.8 * x[:, 3]                       # correlated thigh and shin
    dofs = np.asarray(PARTITIONS["legs"])
    floor = np.array([0.1, 0.2, 0.3, 0.4])
    chol = particle_diffusion(x, dofs, shrink=0.5, floor=floor)
    expected = 0.25 * np.cov(x[:, dofs], rowvar=False, bias=True) + np.diag(floor ** 2)
    # The angles' mean is circular: equal to the arithmetic one to ~1e-7 for a cloud of a few degrees.
    np.testing.assert_allclose(chol @ chol.T, expected, rtol=1e-5, atol=1e-6)


def test_particle_diffusion_wraps_angles_across_180():
    rng = np.random.default_rng(1)
    base = rng.normal(size=(300, N_DOF)) * 2.0
    across = base.copy()
    across[:, 2] = ((base[:, 2] + 180.0 + 180.0) % 360.0) - 180.0   # the same cloud around +-180 deg
    dofs = np.asarray(PARTITIONS["legs"])
    c0 = particle_diffusion(base, dofs, 1.0, np.zeros(4) + 1e-9)
    c1 = particle_diffusion(across, dofs, 1.0, np.zeros(4) + 1e-9)
    np.testing.assert_allclose(c1 @ c1.T, c0 @ c0.T, rtol=1e-8, atol=1e-8)


def test_compass_refine_reaches_the_minimum_of_a_quadratic():
    f = quadratic(TARGET, SCALE)
    x0 = TARGET + np.r_[np.full(14, 3.3), -2.2, 1.7]
    x, e, n = compass_refine(f, x0, float(f(x0)[0]), step=np.full(N_DOF, 4.0), sweeps=40, min_step=1e-3)
    np.testing.assert_allclose(x, TARGET, atol=0.01)
    assert e < 1e-4 and n > 0


@pytest.mark.parametrize("momentum", [True, False])
def test_compass_momentum_probes_only_the_direction_that_improved(momentum):
    """Sweep 1 from below the minimum improves every DOF with its + probe; with momentum, sweep 2
    scores the 16 + probes only (each one DOF above the moved state), without it all 32."""
    calls = []
    f0 = quadratic(TARGET, SCALE)

    def f(states):
        calls.append(np.array(states, float, copy=True))
        return f0(states)

    x0 = TARGET - 3.0
    compass_refine(f, x0, float(f0(x0)[0]), step=np.full(N_DOF, 1.0), sweeps=2, momentum=momentum)
    probes1, probes2 = calls[0], calls[2]          # calls[1]: the first sweep's combined move
    assert len(probes1) == 32 and len(calls[1]) == 1
    moved = calls[1][0]
    np.testing.assert_allclose(moved, x0 + 1.0)     # every DOF moved by its + step
    if momentum:
        assert len(probes2) == 16
        np.testing.assert_allclose(probes2 - moved, np.eye(N_DOF), atol=1e-12)
    else:
        assert len(probes2) == 32


def test_compass_momentum_reaches_the_minimum_in_fewer_evaluations():
    f = quadratic(TARGET, SCALE)
    x0 = TARGET + np.r_[np.full(14, 7.3), -6.2, 5.7]
    runs = {m: compass_refine(f, x0, float(f(x0)[0]), step=np.full(N_DOF, 1.0), sweeps=60, min_step=1e-3,
                              momentum=m) for m in (True, False)}
    for x, e, _ in runs.values():
        np.testing.assert_allclose(x, TARGET, atol=0.01)
    assert runs[True][2] < runs[False][2]


def _two_resolutions(fine_target, coarse_target, calls=None):
    """An objective whose ``level=1`` energy has its minimum at ``coarse_target``; ``calls`` gets
    (level, states) of every call."""
    fine, coarse = quadratic(fine_target, SCALE), quadratic(coarse_target, SCALE)

    def f(states, level=0):
        if calls is not None:
            calls.append((level, np.array(states, float, copy=True)))
        return (coarse if level else fine)(states)
    return f


def test_compass_coarse_sweeps_score_half_resolution_first_then_full():
    """Two coarse sweeps of four: the first call scores the 32 probes and the start at level 1,
    the third sweep's first call the probes and the coarse result at level 0, and the returned
    energy is the full-resolution energy of the returned state."""
    calls = []
    f = _two_resolutions(TARGET, TARGET + 0.5, calls)
    x0 = TARGET + 3.0
    e0 = float(f(x0)[0])
    calls.clear()
    x, e, n = compass_refine(f, x0, e0, step=np.full(N_DOF, 1.0), sweeps=4, coarse_sweeps=2)
    levels = [lv for lv, _ in calls]
    first_fine = levels.index(0)
    assert levels[:first_fine] == [1] * first_fine and set(levels[first_fine:]) == {0}
    assert len(calls[0][1]) == 33
    np.testing.assert_array_equal(calls[0][1][-1], x0)
    assert len(calls[first_fine][1]) % 2 == 1            # the probes and the current state
    assert n == sum(len(s) for _, s in calls)
    assert e == float(f(x[None])[0]) and e < e0


def test_compass_coarse_sweeps_never_return_worse_than_the_start():
    """A coarse energy whose minimum lies far from the fine one's pulls the coarse sweeps away;
    at full resolution the search goes back to its start and still reaches the fine minimum."""
    f = _two_resolutions(TARGET, TARGET + 20.0)
    x0 = TARGET + 0.3
    e0 = float(f(x0)[0])
    for sweeps in (2, 40):          # all sweeps coarse (the end's check), or coarse then fine
        x, e, _ = compass_refine(f, x0, e0, step=np.full(N_DOF, 4.0), sweeps=sweeps, coarse_sweeps=2,
                                 min_step=1e-3)
        assert e <= e0 and e == float(f(x[None])[0])
    np.testing.assert_allclose(x, TARGET, atol=0.01)


def test_compass_refine_never_raises_the_energy():
    rng = np.random.default_rng(2)
    noise = rng.normal(size=1000)

    def bumpy(states):
        s = np.atleast_2d(states)
        return quadratic(TARGET, SCALE)(s) + noise[(np.abs(s).sum(axis=1) * 10).astype(int) % 1000]

    x0 = TARGET + 5.0
    e0 = float(bumpy(x0)[0])
    _, e, _ = compass_refine(bumpy, x0, e0, step=np.full(N_DOF, 2.0), sweeps=5)
    assert e <= e0


def test_partitioned_search_finds_the_minimum_of_a_quadratic():
    f = quadratic(TARGET, SCALE)
    start = TARGET + np.r_[np.full(14, 4.0), 3.0, -3.0]
    cov = np.diag(np.r_[np.full(14, 5.0), 3.0, 3.0] ** 2)
    r = partitioned_search(f, start, cov, np.random.default_rng(3), n_particles=200, stage_layers=2,
                           refine_sweeps=0)
    assert r.energy < 0.5 * float(f(start)[0])
    refined = partitioned_search(f, start, cov, np.random.default_rng(3), n_particles=200, stage_layers=2,
                                 refine_sweeps=12)
    assert refined.energy <= r.energy
    np.testing.assert_allclose(refined.state, TARGET, atol=0.5)
    assert len(r.betas) == 3 * 2 and all(b > 0 for b in r.betas) and not r.degenerate


def test_partitioned_beats_the_flat_search_on_a_separable_problem_at_the_same_budget():
    """The reason for partitioning: a 16-D shell sampled flat finds less than 4-8-D stages in turn."""
    from pftrack.track.apf import annealed_search

    f = quadratic(TARGET, SCALE)
    start = TARGET + np.r_[np.full(14, 4.0), 3.0, -3.0]
    cov = np.diag(np.r_[np.full(14, 5.0), 3.0, 3.0] ** 2)
    flat = [annealed_search(f, start, cov, np.random.default_rng(s), 300, 5).energy for s in range(4)]
    part = [partitioned_search(f, start, cov, np.random.default_rng(s), 200, 2, refine_sweeps=0).energy
            for s in range(4)]                                        # 1400 evaluations vs 1500
    assert np.mean(part) < 0.8 * np.mean(flat), (part, flat)


def test_a_stage_moves_only_its_own_dofs():
    """After the first (proposal) layer, every scored state's other DOF come from a first-layer particle."""
    seen = []

    def f(states):
        s = np.atleast_2d(states)
        seen.append(s.copy())
        return quadratic(TARGET, SCALE)(s)

    cov = np.eye(N_DOF) * 9.0
    partitioned_search(f, TARGET + 2.0, cov, np.random.default_rng(4), n_particles=50,
                       stages=("legs",), stage_layers=3, refine_sweeps=0)
    legs = np.asarray(PARTITIONS["legs"])
    others = np.setdiff1d(np.arange(N_DOF), legs)
    first = {tuple(row) for row in seen[0][:, others]}
    assert len(seen) == 4
    for layer in seen[1:]:
        assert all(tuple(row) in first for row in layer[:, others])
        assert not all(tuple(row) in {tuple(r) for r in seen[0][:, legs]} for row in layer[:, legs])


def test_same_generator_same_result_and_bad_arguments_raise():
    f = quadratic(TARGET, SCALE)
    cov = np.eye(N_DOF) * 4.0
    a = partitioned_search(f, TARGET + 1, cov, np.random.default_rng(5), n_particles=40)
    b = partitioned_search(f, TARGET + 1, cov, np.random.default_rng(5), n_particles=40)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.std, b.std)
    with pytest.raises(PftrackError, match="stage"):
        partitioned_search(f, TARGET, cov, np.random.default_rng(0), n_particles=40, stages=("tail",))
    with pytest.raises(PftrackError, match="particles"):
        partitioned_search(f, TARGET, cov, np.random.default_rng(0), n_particles=1)


def test_all_invalid_particles_make_a_degenerate_search():
    def f(states):
        return np.full(len(np.atleast_2d(states)), np.inf)

    r = partitioned_search(f, TARGET, np.eye(N_DOF), np.random.default_rng(0), n_particles=20)
    assert r.degenerate


def test_coarse_layers_weight_the_first_layers_only_and_never_give_the_estimate():
    levels = []
    f = quadratic(TARGET, SCALE)

    def two_level(states, level=0):
        levels.append(level)
        e = f(states)
        return e - 100.0 if level else e      # a coarse level that would win if it were compared

    r = partitioned_search(two_level, TARGET + 2.0, np.eye(N_DOF) * 4.0, np.random.default_rng(6),
                           n_particles=60, coarse_layers=2, refine_sweeps=2)
    assert levels[:2] == [1, 1] and set(levels[2:]) == {0}
    assert r.energy == pytest.approx(float(f(r.state)[0]))
    everything_coarse = []
    partitioned_search(lambda s, level=0: everything_coarse.append(level) or f(s), TARGET, np.eye(N_DOF),
                       np.random.default_rng(6), n_particles=20, coarse_layers=99, refine_sweeps=0)
    assert everything_coarse[-1] == 0 and everything_coarse[:-1] == [1] * (len(everything_coarse) - 1)


def test_objective_falls_back_to_full_resolution_when_the_coarse_level_cannot_be_built():
    from pftrack.local.prior import GaussianPrior
    from pftrack.track.objective import Objective

    calls = []

    def likelihood(states, level=0):
        calls.append(level)
        if level:
            raise PftrackError("the observed silhouette vanishes at half resolution")
        return np.ones(len(states))

    prior = GaussianPrior.from_cov(np.zeros(10), np.eye(10))
    obj = Objective(likelihood, prior, None, np.zeros(10), np.zeros(10))
    x = np.zeros((3, N_DOF))
    np.testing.assert_array_equal(obj(x, level=1), obj(x))
    obj(x, level=1)
    assert calls == [1, 0, 0, 0]          # tried once, then full resolution for the frame


def test_objective_with_a_single_resolution_likelihood_scores_coarse_calls_at_full_resolution():
    from pftrack.local.prior import GaussianPrior
    from pftrack.track.objective import Objective

    obj = Objective(lambda s: np.arange(len(s), dtype=float), GaussianPrior.from_cov(np.zeros(10), np.eye(10)),
                    None, np.zeros(10), np.zeros(10))
    x = np.zeros((4, N_DOF))
    np.testing.assert_array_equal(obj(x, level=1), obj(x))


def test_compass_steps_out_lets_a_second_call_go_on_where_the_first_stopped():
    """Three sweeps then five from the first's state and steps: the same bits as eight in one call
    (without coarse sweeps or momentum the state and the steps are all a sweep depends on)."""
    f = quadratic(TARGET, SCALE)
    x0 = TARGET + np.r_[np.linspace(-7, 9, 14), -2.2, 1.7]
    e0 = float(f(x0)[0])
    step = np.full(N_DOF, 2.5)
    whole = compass_refine(f, x0, e0, step, sweeps=8)
    st = np.empty(N_DOF)
    x1, e1, n1 = compass_refine(f, x0, e0, step, sweeps=3, steps_out=st)
    assert (st <= step).all() and (st < step).any()
    x2, e2, n2 = compass_refine(f, x1, e1, st, sweeps=5)
    np.testing.assert_array_equal(x2, whole[0])
    assert e2 == whole[1] and n1 + n2 == whole[2]


def test_compass_success_factor_contracts_or_expands_the_improving_steps():
    """On a slope the compass never fails: with factor 1 each sweep moves one step, with 2 the
    moves double (1 + 2 + 4 ...), with 0.5 they halve."""
    def slope(states):
        return -np.atleast_2d(states)[:, 0]

    x0 = np.zeros(N_DOF)
    for factor, travel in ((1.0, 4.0), (2.0, 15.0), (0.5, 1.875)):
        x, e, _ = compass_refine(slope, x0, 0.0, np.r_[1.0, np.zeros(N_DOF - 1)], sweeps=4,
                                 success_factor=factor)
        assert x[0] == pytest.approx(travel) and e == pytest.approx(-travel)


def test_anchored_start_keeps_a_part_at_the_anchor_only_when_the_energy_is_lower():
    f = quadratic(TARGET, SCALE)
    groups = [PARTITIONS[s] for s in ("trunk", "legs", "arms")]
    x = TARGET.copy()
    arms = list(PARTITIONS["arms"])
    x[arms] += 6.0                           # the arms off; an anchor right about them only
    anchor = x.copy()
    anchor[arms] = TARGET[arms]
    anchor[list(PARTITIONS["legs"])] += 9.0
    got, e, n = anchored_start(f, x, float(f(x)[0]), [anchor], groups)
    assert n == 3
    want = x.copy()
    want[arms] = TARGET[arms]
    np.testing.assert_array_equal(got, want)
    assert e == pytest.approx(float(f(want)[0]))
    # Nothing lower: the state comes back unchanged.
    got, e2, _ = anchored_start(f, TARGET, 0.0, [anchor], groups)
    np.testing.assert_array_equal(got, TARGET)
    assert e2 == 0.0


def test_two_start_compass_goes_on_from_the_lower_start():
    """Two basins: the best particle sits in a shallow one, the proposal's mean in the deep one.
    The compass from the particle alone stays shallow; from both starts it reaches the deep floor."""
    deep, shallow = TARGET, TARGET + 15.0
    fine_deep, fine_shallow = quadratic(deep, SCALE * 3), quadratic(shallow, SCALE * 3)

    def f(states, level=0):          # the same energy at both resolutions
        return np.minimum(fine_deep(states), fine_shallow(states) + 2.0)

    best = shallow + 0.7
    mean = deep + 2.0
    step = np.full(N_DOF, 1.0)
    alone, e_alone, _ = compass_refine(f, best, float(f(best)[0]), step, sweeps=8, coarse_sweeps=3)
    x, e, n = _refine(f, best, float(f(best)[0]), mean, step, "two_coarse", 8, 3, False, 1.0)
    assert e < e_alone and np.abs(x - deep).max() < np.abs(alone - deep).max()
    assert e <= min(float(f(best)[0]), float(f(mean)[0])) and n > 0


def test_unknown_compass_start_raises():
    f = quadratic(TARGET, SCALE)
    with pytest.raises(PftrackError, match="compass start"):
        partitioned_search(f, TARGET, np.eye(N_DOF), np.random.default_rng(0), n_particles=4,
                           refine_start="middle")


def test_compass_from_several_starts_in_lockstep_is_each_start_alone_in_fewer_calls():
    """Each start's result, steps and evaluations are those of compass_refine from it alone (the
    energies do not depend on the batch), with one call per round and resolution for all of them."""
    calls = []
    f = _two_resolutions(TARGET, TARGET + 0.4, calls)
    rng = np.random.default_rng(5)
    starts = [TARGET + rng.normal(0, s, N_DOF) for s in (1.0, 4.0, 9.0)]
    energies = [float(f(x)[0]) for x in starts]
    step = np.full(N_DOF, 2.0)
    for coarse, sweeps in ((0, 6), (3, 3), (3, 8)):
        alone, n_alone = [], 0
        for x, e in zip(starts, energies):
            calls.clear()
            st = np.empty(N_DOF)
            alone.append((*compass_refine(f, x, e, step, sweeps=sweeps, coarse_sweeps=coarse, steps_out=st), st))
            n_alone += len(calls)
        calls.clear()
        steps = [np.empty(N_DOF) for _ in starts]
        many, n_calls = compass_refine_many(f, starts, energies, step, sweeps=sweeps, coarse_sweeps=coarse,
                                            steps_out=steps)
        assert n_calls == len(calls) and n_calls < n_alone / 2
        for (x, e, n), (xa, ea, na, sa), st in zip(many, alone, steps):
            np.testing.assert_array_equal(x, xa)
            np.testing.assert_array_equal(st, sa)
            assert e == ea and n == na
