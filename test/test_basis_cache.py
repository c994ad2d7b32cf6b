"""The basis cache shared by the axles of one locomotive (loco_vib.sim.bases, issue 16)."""
import concurrent.futures
import threading

import numpy as np
import pytest

from loco_vib.config import default_config_path, load_config
from loco_vib.sim.bases import SHARED_SPEED_STEP_RAD_S, BasisCache
from loco_vib.sim.integrator import TransmissionSimulator


def test_cache_computes_once_per_key_and_cancels_only_unwanted_jobs():
    cache = BasisCache()
    calls = []
    assert cache.result('a', lambda: calls.append('a') or 1) == 1
    assert cache.result('a', lambda: calls.append('a') or 2) == 1          # cached
    gate = threading.Event()
    f1 = cache.submit('slow', lambda: gate.wait(10) and 'slow')            # occupies the single worker
    f2 = cache.submit('b', lambda: calls.append('b') or 3)
    f3 = cache.submit('b', lambda: calls.append('b') or 4)
    assert f2 is f3
    cache.release('b', f2)                 # one of the two interested callers gives up: still wanted
    assert not f2.cancelled()
    cache.release('b', f3)                 # the second one too, before it started: cancelled
    assert f2.cancelled()
    f4 = cache.submit('b', lambda: calls.append('b') or 5)                 # asked again: a new job
    gate.set()
    assert (f1.result(10), f4.result(10)) == ('slow', 5)
    assert calls == ['a', 'b'] and cache.computed == 3
    assert BasisCache(0.25).snap(335.1032) == pytest.approx(335.0) and BasisCache().snap(335.1032) == 335.1032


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
