"""Per-point block stream state (no ROS import): which blocks a monitor point accepts and at what rate.

A live stream names its sample rate only implicitly, through the ``t`` field of each block. Locking
onto the first block's rate lets one bad first block disable a point for good (every later, valid
block then "differs from the earlier blocks"). ``PointStream`` instead trusts

* the configured rate when one is given (blocks at any other rate are malformed), else
* the majority rate of the last ``vote_blocks`` well-formed blocks: the first block only locks
  provisionally; blocks at a different rate are held back, and as soon as a strict majority of the
  recent blocks agree on another rate the stream re-locks onto it, rebuilds the point's monitor at
  that rate and feeds it the held blocks of that rate, so it recovers by itself and loses only the
  minority blocks.

The same vote guards the timeline: a block that starts before the end of the monitor's newest
sample is held; when ``vote_blocks // 2 + 1`` held blocks follow each other, they are the stream's
timeline now (a replay that looped, a source restart, or good blocks after one stamped in the
future), and the monitor restarts on them ('rewound'). A lone block out of line costs itself.

``malformed`` counts the blocks whose samples the monitor did not use (a block rejected outright,
a held block that was never confirmed, and the blocks accepted under a lock that was overturned).

``StampClock`` turns integer-ns stamps into float seconds on one reference shared by a point's
blocks and the speed samples (a float of epoch seconds would lose the µs).
"""
import math
import statistics
from collections import deque

import numpy as np

# Two block rates within this relative tolerance are the same rate (float32 ``t`` of a 1 s block at
# 20 kHz resolves the rate to ~1e-7; a 0.1 % difference is a different stream, not jitter).
RATE_TOLERANCE = 1e-3
# Sample spacing inside one block may wobble by this fraction of dt (plus float32 rounding of t)
# before the block counts as irregular (a dropped sample is a 100 % jump).
SPACING_TOLERANCE = 0.25
VOTE_BLOCKS = 5
# A block start time must be held by float64 to this fraction of a sample, so the window grid
# (round((T − t_oldest)·fs)) lands on the right sample.
MAX_STAMP_ULP_FRACTION = 0.1


class MalformedBlock(ValueError):
    """A block the stream refuses; the message says which property is wrong."""


def block_rate_hz(t_rel_s):
    """Sample rate (Hz) of one block from its sample times ``t_rel_s`` (s, shape (n,), n >= 2), or
    None for a single sample. Raises MalformedBlock when t is not finite, not increasing, or not
    uniformly spaced."""
    t = np.asarray(t_rel_s, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise MalformedBlock('empty block')
    if not np.all(np.isfinite(t)):
        raise MalformedBlock('time field t is not finite')
    if t.size < 2:
        return None
    d = np.diff(t)
    span = float(t[-1] - t[0])
    if not (np.all(d > 0) and span > 0):
        raise MalformedBlock('time field t is not increasing')
    dt = span / (t.size - 1)          # the least-squares-like span estimate: float32 jitter averages out
    slack = SPACING_TOLERANCE * dt + 2.0 * float(np.spacing(np.float32(np.max(np.abs(t)))))
    worst = float(np.max(np.abs(d - dt)))
    if worst > slack:
        raise MalformedBlock(f'time field t is not uniformly spaced (a step differs from the mean '
                             f'{dt * 1e6:.3f} µs by {worst * 1e6:.3f} µs)')
    fs = 1.0 / dt
    if not math.isfinite(fs):
        raise MalformedBlock('time field t steps are too small')
    # t travels as float32: the span is known to ~2 ulp, so is the rate (relatively). The simplest
    # rate within that resolution is the answer (a whole number of Hz if one fits, as rates are).
    resolution = fs * 2.0 * float(np.spacing(np.float32(np.max(np.abs(t))))) / span
    if abs(fs - round(fs)) <= resolution:
        return float(round(fs))
    return float(round(fs, 3))


def same_rate(a, b, tolerance=RATE_TOLERANCE):
    return abs(a - b) <= tolerance * max(abs(a), abs(b))


class StampClock:
    """Seconds since a whole-second reference taken from the first stamp seen (integer ns in)."""

    def __init__(self):
        self.ref_ns = None

    def seconds(self, stamp_ns):
        stamp_ns = int(stamp_ns)
        if self.ref_ns is None:
            self.ref_ns = (stamp_ns // 1_000_000_000) * 1_000_000_000
        return (stamp_ns - self.ref_ns) * 1e-9


class PointStream:
    """The block stream of one point: rate lock, held blocks and the point's monitor.

    make_monitor(rate_hz) -> a fresh PointMonitor (or anything with ``push(t0_s, accel)`` and
    ``fs``) at that rate. rate_hz: the configured sample rate (Hz), or None/0 to follow the majority
    of the last ``vote_blocks`` blocks.
    """

    def __init__(self, make_monitor, rate_hz=None, vote_blocks=VOTE_BLOCKS, tolerance=RATE_TOLERANCE):
        if rate_hz is not None and rate_hz != 0 and not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f'sample rate must be a positive number of Hz (or 0 = follow the stream), got {rate_hz!r}')
        if vote_blocks < 1:
            raise ValueError(f'vote_blocks must be >= 1, got {vote_blocks}')
        self._make_monitor = make_monitor
        self.configured_rate_hz = float(rate_hz) if rate_hz else None
        self.vote_blocks = int(vote_blocks)
        self.tolerance = tolerance
        self.monitor = None
        self.malformed = 0
        self.last_error = ''                           # why the latest refused block was refused
        self.relocks = 0
        self.rewinds = 0                               # restarts on a timeline that went back
        self._behind = []                              # (t0_s, accel) held: behind the monitor's newest
        self._votes = deque(maxlen=self.vote_blocks)   # rates of the recent well-formed blocks
        self._held = deque()                           # (seq, rate, t0_s, accel) not at the locked rate
        self._seq = 0                                  # count of voting blocks
        self._accepted_since_lock = 0
        self._confirmed = False                        # a majority has agreed with the lock

    @property
    def rate_hz(self):
        """The rate the point is analysed at (Hz), or None before the first usable block."""
        return None if self.monitor is None else self.monitor.fs

    def push(self, t0_s, t_rel_s, accel_n3):
        """Offer one decoded block: t0_s = stamp time of the block (s, StampClock seconds), t_rel_s (n,)
        sample times since the stamp (s), accel_n3 (n, 3) m/s².

        Returns 'accepted' (fed to the monitor), 'held' (at a rate other than the lock's, or behind
        the monitor's timeline; used if later blocks confirm it), 'relocked' (this block made its
        rate the majority: the monitor was rebuilt at that rate and fed the held blocks) or
        'rewound' (it confirmed a timeline that went back: the monitor restarted on it). Raises
        MalformedBlock, counted in ``malformed``, when the block cannot be used.
        """
        try:
            return self._push(t0_s, t_rel_s, accel_n3)
        except ValueError as exc:
            self.malformed += 1
            self.last_error = str(exc)
            if isinstance(exc, MalformedBlock):
                raise
            raise MalformedBlock(str(exc)) from None

    def reject(self, why):
        """Count a block refused before it reached the stream (e.g. a bad layout); returns the error."""
        self.malformed += 1
        self.last_error = str(why)
        return MalformedBlock(str(why))

    def _push(self, t0_s, t_rel_s, accel_n3):
        fs = block_rate_hz(t_rel_s)
        a = np.asarray(accel_n3)
        if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] != np.size(t_rel_s):
            raise MalformedBlock(f'acceleration block must have shape ({np.size(t_rel_s)}, 3), got {a.shape}')
        if not np.all(np.isfinite(a)):
            raise MalformedBlock('acceleration block contains NaN or inf')
        t0 = float(t0_s) + float(t_rel_s[0])
        if not math.isfinite(t0):
            raise MalformedBlock('block start time is not finite')
        if fs is None:                                   # one sample: fits any lock, cannot vote
            fs = self.configured_rate_hz or self.rate_hz
            if fs is None:
                raise MalformedBlock('cannot tell the sample rate from a 1-sample block')
        if math.ulp(t0) > MAX_STAMP_ULP_FRACTION / fs:
            # float64 seconds this far out cannot hold the sample times apart: the window grid would fall
            # between samples (an epoch stamp, ~1.8e9 s, is 2.4e-7 s apart, 1/200 of a 20 kHz step)
            raise MalformedBlock(f'block start time {t0:.6g} s is too large to resolve its {fs:.6g} Hz sample '
                                 f'spacing (float64 steps of {math.ulp(t0):.3g} s there, must be <= '
                                 f'{MAX_STAMP_ULP_FRACTION:g} of a sample)')
        elif self.configured_rate_hz is None:
            self._seq += 1
            self._votes.append(fs)
        if self.configured_rate_hz is not None:
            if not same_rate(fs, self.configured_rate_hz, self.tolerance):
                raise MalformedBlock(f'sample rate {fs:.3f} Hz differs from the configured '
                                     f'{self.configured_rate_hz:.3f} Hz')
            if self.monitor is None:
                self._lock(self.configured_rate_hz)
            return self._accept(t0, a)
        if self.monitor is None:
            self._lock(fs)
        majority = self._majority()
        if majority is not None and same_rate(majority, self.monitor.fs, self.tolerance):
            self._confirmed = True
        if same_rate(fs, self.monitor.fs, self.tolerance):
            verdict = self._accept(t0, a)
            self._expire_held()
            return verdict
        self._held.append((self._seq, fs, t0, a))
        self._expire_held()
        if majority is None or not same_rate(majority, fs, self.tolerance):
            return 'held'
        self._relock(majority)
        return 'relocked'

    def _relock(self, majority):
        """Rebuild the monitor at the new majority rate (Hz) and feed it the held blocks of that rate."""
        if not self._confirmed:                          # the provisional lock was the minority
            self.malformed += self._accepted_since_lock
        held = [(t, blk) for _, r, t, blk in self._held if same_rate(r, majority, self.tolerance)]
        self.malformed += len(self._held) - len(held)
        self._held.clear()
        self._lock(majority)
        self.relocks += 1
        self._feed_all(held)

    def _accept(self, t0, a):
        """Feed a block at the locked rate, unless it goes back on the monitor's timeline: such blocks
        are held until ``vote_blocks // 2 + 1`` of them follow each other, which makes them the
        stream's timeline now (a source restart, or a block stamped in the future before them):
        then the monitor restarts on them ('rewound'). A lone block out of line is malformed."""
        mon = self.monitor
        dt = 1.0 / mon.fs
        newest = mon.newest_t
        if newest is None or t0 >= newest + 0.5 * dt:
            self.malformed += len(self._behind)
            self._behind.clear()
            self._feed(t0, a)
            return 'accepted'
        if self._behind:
            t_prev, a_prev = self._behind[-1]
            if abs(t0 - (t_prev + a_prev.shape[0] * dt)) > 1.5 * dt:     # not the held chain's successor
                self.malformed += len(self._behind)
                self._behind.clear()
        self._behind.append((t0, a))
        if len(self._behind) < self.vote_blocks // 2 + 1:
            return 'held'
        blocks = list(self._behind)
        self._behind.clear()
        self._lock(mon.fs)
        self.rewinds += 1
        self._feed_all(blocks)
        return 'rewound'

    def _majority(self):
        """The rate a strict majority of the recent votes agree on (Hz), or None."""
        need = self.vote_blocks // 2 + 1
        for r in self._votes:
            agree = [v for v in self._votes if same_rate(v, r, self.tolerance)]
            if len(agree) >= need:
                return float(round(statistics.median(agree), 3))   # np.median's value, 10× cheaper for 5
        return None

    def _expire_held(self):
        """Held blocks older than the vote window can no longer win a vote: they are malformed."""
        while self._held and self._held[0][0] <= self._seq - self.vote_blocks:
            self._held.popleft()
            self.malformed += 1

    def _lock(self, rate_hz):
        self.malformed += len(self._behind)
        self._behind.clear()
        self.monitor = self._make_monitor(rate_hz)
        self._accepted_since_lock = 0
        self._confirmed = self.vote_blocks == 1

    def _feed_all(self, blocks):
        for t, blk in blocks:
            try:
                self._feed(t, blk)
            except MalformedBlock:
                self.malformed += 1

    def _feed(self, t0, a):
        try:
            self.monitor.push(t0, a)
        except ValueError as exc:
            raise MalformedBlock(str(exc)) from None
        self._accepted_since_lock += 1
