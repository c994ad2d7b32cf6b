"""Static points and modal bases of the linearised model, computed once and shared (issue 16).

The axles of one locomotive run the same machine at the same speed and torque, so their
linearisations are identical: the static point (Newton solve) with its pseudo-modal reduction, and
the complex modal basis at a speed (sim/modal_basis.py; some 40 ms of CPU each for the default
model) depend only on the model, the integrator's step settings, the torque and the motor speed. A
``BasisCache`` hands the same result to every simulator that asks for the same key, computing it
once, in the thread of the first caller (the others wait for it).

``TransmissionSimulator`` makes a private cache when it is given none (nothing is shared and speeds
are used as asked). A cache shared by several simulators snaps requested basis speeds to a grid
of ``speed_step_rad_s`` so that axles whose ramps started a few blocks apart ask for the same key.
The basis speed only sets the gyroscopic and creep-damping terms (angles, mesh phase and cage follow
the true speed), and the grid (0.25 rad/s, 2.4 rpm) is well inside the re-basing tolerance
(2.5 % of the speed, at least 0.5 rad/s).

``prefetch`` starts a computation on the cache's worker thread (one per cache) so that a simulator
on a speed ramp has its next basis ready when the ramp gets there (TransmissionSimulator predicts
it): the result is the same whichever thread computes it (a basis is a function of its key), so
prefetching changes when the CPU does the work, never what the simulator computes.
"""
import concurrent.futures
import threading
from collections import OrderedDict

SHARED_SPEED_STEP_RAD_S = 0.25


class BasisCache:
    """Results by key, computed once; thread-safe.

    speed_step_rad_s: grid of the basis speeds (0 = exact speeds); max_entries: results kept (least
    recently used dropped); ``computed`` counts the computations, ``requests`` all requests.
    """

    def __init__(self, speed_step_rad_s=0.0, max_entries=16):
        self.speed_step_rad_s = float(speed_step_rad_s)
        self.max_entries = int(max_entries)
        self._lock = threading.Lock()
        self._entries = OrderedDict()     # key -> Future (done, or being computed by its first caller)
        self.computed = 0
        self.requests = 0
        self._worker = None               # ThreadPoolExecutor of prefetch, made at the first one

    def snap(self, speed):
        """Basis speed (rad/s) for a requested speed: on the grid when one is set."""
        step = self.speed_step_rad_s
        return speed if step <= 0 else round(speed / step) * step

    def prefetch(self, key, compute):
        """Start ``compute()`` for ``key`` on the worker thread unless it is cached or under way; returns at
        once. A later ``result(key, ...)`` waits for it. A failed prefetch is forgotten (the request that
        needs it computes again and raises in its own thread)."""
        with self._lock:
            if key in self._entries:
                return
            future = self._new_entry(key)
            if self._worker is None:
                self._worker = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix='basis-prefetch')
        self._worker.submit(self._fill, key, future, compute)

    def result(self, key, compute):
        """``compute()`` for ``key``: cached, awaited if another thread is computing it, else computed here."""
        with self._lock:
            self.requests += 1
            future = self._entries.get(key)
            mine = future is None
            if mine:
                future = self._new_entry(key)
            else:
                self._entries.move_to_end(key)
        if mine:
            self._fill(key, future, compute)     # outside the lock: other requests for it wait on the future
        return future.result()

    def _new_entry(self, key):
        """A pending entry for ``key``, counted, the oldest entries dropped beyond max_entries (lock held)."""
        future = self._entries[key] = concurrent.futures.Future()
        self.computed += 1
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
        return future

    def _fill(self, key, future, compute):
        """Set ``future`` to ``compute()``; a failed computation is not cached (the next request retries)."""
        try:
            future.set_result(compute())
        except BaseException as exc:
            with self._lock:
                if self._entries.get(key) is future:
                    del self._entries[key]
            future.set_exception(exc)
