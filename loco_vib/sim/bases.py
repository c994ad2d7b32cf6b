"""Static points and modal bases of the linearised model, computed once and shared (issue 16).

The axles of one locomotive run the same machine at the same speed and torque, so their
linearisations are identical: the static point (Newton solve) and the complex modal basis (an
eigen-decomposition, about 0.2 s of CPU for the default model) depend only on the model, the
integrator's step settings, the motor speed and the torque. A ``BasisCache`` hands the same result
to every simulator that asks for the same key, computing it once, in one worker thread.

``TransmissionSimulator`` makes a private cache when it is given none (nothing is shared and speeds
are used as asked). A cache shared by several simulators snaps requested basis speeds to a grid
of ``speed_step_rad_s`` so that axles whose ramps started a few blocks apart ask for the same key.
The basis speed only sets the gyroscopic and creep-damping terms (angles, mesh phase and cage follow
the true speed), and the grid (0.25 rad/s, 2.4 rpm) is well inside the re-basing tolerance
(5 % of the speed, at least 1 rad/s).
"""
import concurrent.futures
import threading
from collections import OrderedDict

SHARED_SPEED_STEP_RAD_S = 0.25


class BasisCache:
    """Futures of (op, K, C, basis) by key, computed once; thread-safe.

    speed_step_rad_s: grid of the basis speeds (0 = exact speeds); max_entries: results kept (least
    recently used dropped); ``computed`` counts the computations, ``requests`` all requests.
    """

    def __init__(self, speed_step_rad_s=0.0, max_entries=16):
        self.speed_step_rad_s = float(speed_step_rad_s)
        self.max_entries = int(max_entries)
        self._lock = threading.Lock()
        self._entries = OrderedDict()     # key -> [Future, interested simulators]
        self._pool = None
        self.computed = 0
        self.requests = 0

    def snap(self, speed):
        """Basis speed (rad/s) for a requested speed: on the grid when one is set."""
        step = self.speed_step_rad_s
        return speed if step <= 0 else round(speed / step) * step

    def submit(self, key, compute):
        """Future of ``compute()`` for ``key``, started in the worker thread unless already there."""
        with self._lock:
            self.requests += 1
            entry = self._entries.get(key)
            if entry is None or entry[0].cancelled():
                if self._pool is None:
                    self._pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix='loco_vib_basis')
                entry = [self._pool.submit(self._counted, compute), 0]
                self._store(key, entry)
            entry[1] += 1
            self._entries.move_to_end(key)
            return entry[0]

    def result(self, key, compute):
        """``compute()`` for ``key``, now: a finished or running entry is awaited, else it runs in this thread."""
        with self._lock:
            self.requests += 1
            entry = self._entries.get(key)
            if entry is not None and not entry[0].cancelled():
                self._entries.move_to_end(key)
                future = entry[0]
            else:
                future = None
        if future is not None:
            return future.result()
        value = self._counted(compute)
        done = concurrent.futures.Future()
        done.set_result(value)
        with self._lock:
            self._store(key, [done, 0])
        return value

    def release(self, key, future):
        """A simulator no longer wants ``future``: cancelled if nobody else does and it has not started."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is None or entry[0] is not future:
                future.cancel()
                return
            entry[1] = max(entry[1] - 1, 0)
            if entry[1] == 0 and future.cancel():
                del self._entries[key]

    def _counted(self, compute):
        with self._lock:
            self.computed += 1
        return compute()

    def _store(self, key, entry):
        self._entries[key] = entry
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
