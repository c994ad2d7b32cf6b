"""The basis cache shared by the axles of one locomotive (loco_vib.sim.bases, issue 16)."""
import concurrent.futures
import threading

import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.bases import SHARED_SPEED_STEP_RAD_S, BasisCache
from loco_vib.sim.integrator import TransmissionSimulator


def test_cache_computes_once_per_key_also_when_asked_concurrently():
    cache = BasisCache(max_entries=2)
    calls = []
    assert cache.result('a', lambda: calls.append('a') or 1) == 1
    assert cache.result('a', lambda: calls.append('a') or 2) == 1          # cached
    started, gate = threading.Event(), threading.Event()

    def slow():
        calls.append('slow')
        started.set()
        gate.wait(10)
        return 'slow'
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        first = pool.submit(cache.result, 'b', slow)
        started.wait(10)
        second = pool.submit(cache.result, 'b', lambda: calls.append('again') or 'again')  # waits for the first
        gate.set()
        assert (first.result(10), second.result(10)) == ('slow', 'slow')
    assert calls == ['a', 'slow'] and (cache.computed, cache.requests) == (2, 4)
    cache.result('c', lambda: 3)                          # a third key: the least recently used ('a') is dropped
    assert cache.result('a', lambda: 4) == 4 and cache.computed == 4
    with pytest.raises(ZeroDivisionError):                # a failure is raised, not cached
        cache.result('d', lambda: 1 / 0)
    assert cache.result('d', lambda: 5) == 5
    assert BasisCache(0.25).snap(335.1032) == pytest.approx(335.0) and BasisCache().snap(335.1032) == 335.1032


def test_prefetch_runs_on_the_worker_and_a_request_waits_for_it_or_recomputes_after_a_failure():
    cache = BasisCache()
    main = threading.get_ident()
    gate = threading.Event()

    def slow():
        gate.wait(10)
        return threading.get_ident()
    cache.prefetch('a', slow)
    cache.prefetch('a', lambda: 'twice')                  # under way: not started again
    assert (cache.computed, cache.requests) == (1, 0)
    gate.set()
    worker = cache.result('a', lambda: 'not used')        # waits for the worker's result
    assert worker != main and (cache.computed, cache.requests) == (1, 1)
    cache.prefetch('b', lambda: 1 / 0)                    # a failed prefetch is forgotten ...
    cache._worker.submit(lambda: None).result(10)         # (the worker is done with it)
    assert cache.result('b', lambda: 'again') == 'again'  # ... and the request computes it itself


def test_ramp_prefetch_gives_the_same_samples_and_computes_the_bases_it_installs():
    """A speed ramp with and without prefetch: bit-identical samples, the same bases, none computed in vain
    (each prefetched basis was the one a block then installed)."""
    cfg = load_config(default_config_path())
    runs = {}
    for prefetch in (True, False):
        sim = TransmissionSimulator(cfg, seed=2, prefetch_bases=prefetch)
        sim.apply_settings(sim.settings.updated(speed_rpm=2400.0, speed_ramp_rpm_per_s=1000.0))
        x, speeds = [], []
        for _ in range(20):
            x.append(sim.step_block(1000).accel['bearing_left'])
            speeds.append(sim._basis['speed'])
        runs[prefetch] = np.concatenate(x), speeds, sim.basis_cache
    (x1, s1, c1), (x0, s0, c0) = runs[True], runs[False]
    np.testing.assert_array_equal(x1, x0)
    assert s1 == s0 and len(set(s0)) >= 5                 # 3200 → 2400 rpm: a basis every 5 % of speed
    assert (c1.computed, c1.requests) == (c0.computed, c0.requests)
    assert c1._worker is not None and c0._worker is None


def _ramp_run(sim, blocks, change_at, rpm):
    out = []
    for k in range(blocks):
        if k == change_at:
            sim.apply_settings(sim.settings.updated(speed_rpm=rpm))
        blk = sim.step_block(1000)
        out.append(np.hstack([blk.accel[p] for p in sim.points]))
    return np.vstack(out)


def test_sharing_axles_compute_each_basis_once_and_get_the_results_they_would_alone():
    cfg = load_config(default_config_path())
    # alone: its own cache on the same speed grid
    alone_cache = BasisCache(SHARED_SPEED_STEP_RAD_S)
    alone = _ramp_run(TransmissionSimulator(cfg, seed=4, bases=alone_cache), 30, 2, 2900.0)
    # two axles of one locomotive: the same axle, and another with its own seed whose set-point
    # arrives three blocks later (a different block partition of the ramp)
    shared = BasisCache(SHARED_SPEED_STEP_RAD_S)
    a = TransmissionSimulator(cfg, seed=4, bases=shared)
    b = TransmissionSimulator(cfg, seed=9, bases=shared)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:        # stepped concurrently, as in the node
        fa = pool.submit(_ramp_run, a, 30, 2, 2900.0)
        fb = pool.submit(_ramp_run, b, 30, 5, 2900.0)
        out_a, out_b = fa.result(), fb.result()
    assert a._basis['speed'] != a._bases.snap(3200 * np.pi / 30)  # bases were re-built on the ramp
    assert np.array_equal(out_a, alone)                           # sharing changes nothing for an axle
    assert not np.allclose(out_a, out_b)                          # the other axle is another axle
    assert shared.computed == alone_cache.computed                # ... and costs no basis of its own
    assert shared.requests > alone_cache.requests
