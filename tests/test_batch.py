"""fit_many's batches: chunks of one compiled width whatever the count, and worker threads that change nothing."""

from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._fit import _solve
from brdffit._fit._batch import in_groups


def _problems(count, seed=0):
    rng = np.random.default_rng(seed)
    return [brdffit.synthesize("mgo", pattern="hemisphere", samples=60, seed=seed * 1000 + i,
                               params={"c3": float(rng.uniform(0.15, 0.6))}).replace(sigma=None) for i in range(count)]


def _widths():
    """The batch widths of every compiled solve and continuation (the leading axis of their arguments)."""
    return {signature[2][0][0][0] for p in (_solve._solve_batch, _solve._continue_batch) for signature in p._live}


def test_every_chunk_of_a_batch_has_one_width_whatever_the_count(monkeypatch):
    # the noise model's later passes search again subsets of every size: each size had been a compilation of its
    # own (fit_many over 100 problems: 15 s, of which 0.5 s solving)
    from collections import OrderedDict

    for p in (_solve._solve_batch, _solve._continue_batch):  # this test's programs alone, not the worker's others
        monkeypatch.setattr(p, "_live", OrderedDict())
    for count, seed in ((21, 1), (13, 2), (27, 3)):
        brdffit.fit_many(_problems(count, seed), "blinn", chunk_size=16, uncertainty="model", workers=1)
    assert _widths() == {16}


def test_worker_threads_give_the_same_fits_as_one():
    ms = _problems(40, seed=4)
    one = brdffit.fit_many(ms, "blinn", chunk_size=16, uncertainty="model", workers=1)
    three = brdffit.fit_many(ms, "blinn", chunk_size=16, uncertainty="model", workers=3)
    assert [r.source for r in three] == [r.source for r in one]
    for a, b in zip(three, one):
        # each problem's solve is its own; the host's stacked algebra (the noise profile, the errors) runs over a
        # group, and NumPy's kernels round a group of another size differently in the last bits
        assert a.message == b.message
        assert all(abs(a.params[k] - b.params[k]) <= 1e-12 * abs(b.params[k]) for k in b.params)
        # the errors are stacked over a group (brdffit._fit._stacked): another group, other roundings
        assert all(abs(a.stderr[k] - b.stderr[k]) <= 1e-12 * abs(b.stderr[k]) for k in b.stderr)


def test_groups_are_whole_chunks_in_order():
    seen = []

    def solve(group):
        seen.append(len(group))
        return [2 * x for x in group]

    assert in_groups(solve, range(300), chunk_size=16, workers=3) == [2 * x for x in range(300)]
    assert all(n % 16 == 0 for n in seen[:-1]) and sorted(seen) != [300]  # several groups, whole chunks but the last


@pytest.mark.parametrize("with_sigma", [False, True])
def test_the_next_group_s_search_runs_while_the_last_group_is_judged_and_changes_nothing(monkeypatch, with_sigma):
    """On one thread, each group's first search is dispatched before the group before it is judged (the device
    solves it meanwhile); the fits are those of groups solved one after another."""
    from brdffit._fit import _batch
    from brdffit._judge import _lsq

    ms = _problems(40, seed=5)
    if with_sigma:
        ms = [m.replace(sigma=np.full(len(m), 0.01)) for m in ms]
    events = []
    dispatch, judge = _lsq.dispatch_ahead, _lsq._results
    monkeypatch.setattr(_lsq, "dispatch_ahead", lambda spec, part, *a: events.append(("search", len(part))) or
                        dispatch(spec, part, *a))
    from brdffit._judge import _noise_passes

    def judged(spec, part, *a, **k):
        events.append(("judge", len(part)))
        return judge(spec, part, *a, **k)

    monkeypatch.setattr(_lsq, "_results", judged)
    monkeypatch.setattr(_noise_passes, "_results", judged)
    piped = brdffit.fit_many(ms, "blinn", chunk_size=4, uncertainty="model")
    assert events[:3] == [("search", 16), ("search", 16), ("judge", 16)], events  # groups of 4 chunks of 4
    assert events.count(("search", 16)) == 2 and ("search", 8) in events
    monkeypatch.setattr(_lsq, "in_groups", lambda solve, items, chunk, workers, ahead=None: _batch.in_groups(
        solve, items, chunk, workers))
    plain = brdffit.fit_many(ms, "blinn", chunk_size=4, uncertainty="model")
    for a, b in zip(piped, plain):
        assert a.message == b.message and a.params == b.params and a.stderr == b.stderr


def test_a_small_batch_runs_at_the_power_of_two_that_holds_it():
    from brdffit._fit._batch import batch_width

    assert [batch_width(n, 64) for n in (1, 2, 5, 8, 9, 64, 65, 1000)] == [1, 2, 8, 8, 16, 64, 64, 64]
    assert batch_width(5, 10_000) == 8  # a large chunk_size does not pad a few problems to it


def test_a_batch_runs_on_one_thread_unless_asked(monkeypatch):
    # threads are opt-in: concurrent executions on XLA's CPU runtime are not known to be free of deadlock
    from brdffit._fit import _batch

    def no_pool(*args, **kwargs):
        raise AssertionError("fit_many started worker threads by default")

    monkeypatch.setattr(_batch, "ThreadPoolExecutor", no_pool)
    ms = _problems(40, seed=4)
    assert all(r.converged for r in brdffit.fit_many(ms, "blinn", chunk_size=16, uncertainty="model"))
    with pytest.raises(AssertionError, match="worker threads"):
        brdffit.fit_many(ms, "blinn", chunk_size=16, uncertainty="model", workers=2)


def test_a_spectral_fit_continues_on_its_channel_grid_to_the_same_optimum(monkeypatch):
    """One problem of several channels continues on its (channels x directions) grid: the model once per direction.
    The optimum, the errors and the verdict are those of the scattered samples (the same residuals, reordered)."""
    import brdffit
    from brdffit._fit import _batch

    m = brdffit.load(Path(__file__).resolve().parents[1] / "data_synthetic" / "mgo_blinn_hemisphere_spectral.csv")
    m = m.replace(sigma=None)
    laid = []
    original = _batch._on_grid
    monkeypatch.setattr(_batch, "_on_grid", lambda *args: laid.append(original(*args)) or laid[-1])
    on_grid = brdffit.fit(m, "blinn", visual=False, check_energy=False)
    assert laid and all(x is not None for x in laid)
    channels, directions = len(on_grid.channels), laid[0][1].shape[1]
    assert laid[0][0].y.shape == (channels * directions,) and directions >= len(m) // channels
    monkeypatch.setattr(_batch, "_on_grid", lambda *args: None)
    scattered = brdffit.fit(m, "blinn", visual=False, check_energy=False)
    for k, v in scattered.params.items():
        assert on_grid.params[k] == pytest.approx(v, rel=1e-9, abs=1e-12)
        if scattered.stderr[k] is not None:
            assert on_grid.stderr[k] == pytest.approx(scattered.stderr[k], rel=1e-7)
    assert on_grid.adequate == scattered.adequate and on_grid.converged and scattered.converged
