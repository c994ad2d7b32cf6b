"""Ranges of every size the user controls: one definition each (no ROS import).

A size with no upper bound lets one typo take the machine down (``elements: 100000000`` grew to
13.5 GB before it was killed). Each ``SizeLimit`` here bounds memory and run time; the config
loader, the commands and the nodes' parameter descriptors all read these objects, and a value out
of range is refused with one line naming the field and the limit::

    shafts[0].segments[0].elements: must be <= 200 (FE elements per segment), got 100000000

Upper bounds and what they cost (measured on the 2-core build machine, see the README):
the FE model is dense, so a modal solve grows as (total elements)³ — the default machine
(35 elements in the file, 40 once a node is inserted at each component) takes 4.6 s and 90 MB,
209 elements 84 s and 0.44 GB; 300 elements is a few minutes.
"""
import math
import reprlib
import sys
from dataclasses import dataclass


class LimitError(ValueError):
    """A user-controlled size outside its range; the message is ``<field>: <limit>, got <value>``."""


_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict = 60, 60, 6, 4


def shown(value):
    """repr of a value for an error message, shortened (a field may hold a 10 000-entry list)."""
    return _SHOW.repr(value)


def finite_number(field, value, kind='a number', note='', error=LimitError):
    """``value`` as a float when it is a real number (int or float, not bool) within the float range
    and finite, else LimitError naming ``field``. The one "finite number" rule of every file loader
    (machine config, scenario, dataset SPEC) and the settings table: YAML reads ``.nan``/``.inf`` as
    floats and 400 digits as an int that float() cannot hold, and NaN passes every ``<``/``>`` check.

    kind: what the value must be, for the type message ('a number in rpm'); note: text after the
    limit in both messages (' (FE elements per segment)'); error: the exception class raised (a
    loader passes its own, e.g. ConfigError)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f'{field}: must be {kind}{note}, got {shown(value)}')
    try:
        number = float(value)
    except OverflowError:      # an int beyond ±1.8e308
        digits = int(abs(value).bit_length() * math.log10(2)) + 1      # str() of it may be refused
        raise error(f'{field}: must be finite (within ±{sys.float_info.max:.3g}){note}, got an integer '
                         f'of about {digits} digits') from None
    if not math.isfinite(number):
        raise error(f'{field}: must be finite{note}, got {number!r}')
    return number


def _fmt(x):
    """A limit or value for a message: whole numbers without a decimal point (200, not 200.0)."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f'{x:g}'


def number_in_range(field, value, lo=None, hi=None, *, lo_open=False, unit='', note='', error=LimitError):
    """``value`` as a float when finite_number accepts it and lo <= value <= hi (lo < value when
    ``lo_open``; a bound of None is no bound), else ``error`` naming ``field`` and the violated limit::

        --fmax: must be > 10 Hz (above --fmin), got 5
        --speed: must be finite and >= 0 rad/s (motor shaft speed), got nan

    unit: of the value and its limits; note: text after the limit (as for finite_number). The one
    range rule of a command's numeric option and of SizeLimit."""
    u = f' {unit}' if unit else ''
    limits = ([f'{">" if lo_open else ">="} {_fmt(lo)}{u}'] if lo is not None else []) + \
        ([f'<= {_fmt(hi)}{u}'] if hi is not None else [])
    rule = {0: '', 1: ' and {}', 2: ', {} and {}'}[len(limits)].format(*limits)    # after 'must be finite'
    number = finite_number(field, value, note=rule + note, error=error)
    if lo is not None and (number <= lo if lo_open else number < lo):
        raise error(f'{field}: must be {limits[0]}{note}, got {_fmt(value)}')
    if hi is not None and number > hi:
        raise error(f'{field}: must be {limits[-1]}{note}, got {_fmt(value)}')
    return number


def at_least_one_sample(field, value_s, fs, where='', error=LimitError):
    """``value_s`` (s) if it spans at least one sample at ``fs`` Hz, else ``error`` naming ``field``
    (``window_s: must be >= 5e-05 s (one sample at the bag's 20000 Hz), got 1e-09``): the rule for
    a window or hop of an export (``where``: "the bag's ") and of a dataset SPEC (the run's rate)."""
    return number_in_range(field, value_s, lo=1.0 / fs, unit='s', note=f' (one sample at {where}{fs:g} Hz)',
                           error=error)


@dataclass(frozen=True)
class SizeLimit:
    """Closed range [lo, hi] of one user-controlled size. what: what is counted (for the message),
    unit: its unit ('' for counts), integer: whether only whole numbers are allowed."""

    what: str
    lo: float
    hi: float
    unit: str = ''
    integer: bool = True

    def check(self, field, value):
        """value (as int or float) if it lies in [lo, hi], else LimitError naming field and limit."""
        finite_number(field, value, note=f' ({self.what})')
        if self.integer and (isinstance(value, float) and not value.is_integer()):
            raise LimitError(f'{field}: must be a whole number ({self.what}), got {value!r}')
        number_in_range(field, value, self.lo, self.hi, unit=self.unit, note=f' ({self.what})')
        return int(value) if self.integer else float(value)


# --- the machine (config file) ---------------------------------------------------------------------
CONFIG_FILE_BYTES = SizeLimit('size of a YAML machine, scenario or dataset SPEC file', 0, 4_000_000, 'bytes')
ELEMENTS_PER_SEGMENT = SizeLimit('FE elements per segment', 1, 200)
TOTAL_ELEMENTS = SizeLimit('FE elements of all shafts together; the model is dense', 1, 300)
SEGMENTS_PER_SHAFT = SizeLimit('segments per shaft', 1, 100)
COMPONENTS_PER_SHAFT = SizeLimit('components per shaft', 0, 100)
SHAFTS = SizeLimit('shafts', 1, 20)
ROLLERS = SizeLimit('rollers per row', 3, 100)
GEAR_TEETH = SizeLimit('gear teeth', 6, 400)
MESH_HARMONICS = SizeLimit('entries of the mesh-stiffness harmonics list', 1, 50)
SMOOTHING_HARMONICS = SizeLimit('Fourier harmonics of the smoothed mesh stiffness', 1, 200)

# --- streams and runs --------------------------------------------------------------------------------
SAMPLE_RATE_HZ = SizeLimit('output sample rate', 100.0, 1.0e6, 'Hz', integer=False)
BLOCK_SIZE = SizeLimit('samples per block', 1, 100_000)
SIMULATE_DURATION_S = SizeLimit('simulated time of one offline run; 20 kHz fills ~1.3 MB/s of bag',
                                1e-3, 3600.0, 's', integer=False)
# builtin_interfaces/Time holds int32 seconds: a first stamp beyond 2038-01-19 cannot be encoded
START_TIME_NS = SizeLimit('stamp of the first sample, ns since the epoch (builtin_interfaces/Time: int32 s)',
                          0, (2 ** 31 - 1) * 10 ** 9, 'ns')
SEED = SizeLimit('random seed', 0, 2 ** 31 - 1)          # the simulator node's seed parameter, scenarios, simulate
DEMO_DURATION_S = SizeLimit('run time of the demo graph', 1.0, 3600.0, 's', integer=False)

# --- the monitor (node parameters and MonitorSettings: the node, analyze and score) ---------------------
# a window or grid step far beyond a bag's length leaves one degenerate window whose end time float64
# cannot place (1e300 s: zeros analysed as data), so both are bounded like the node's parameters
MONITOR_WINDOW_S = SizeLimit('analysis window length', 0.1, 60.0, 's', integer=False)
MONITOR_UPDATE_PERIOD_S = SizeLimit('time between analyses', 0.05, 60.0, 's', integer=False)
EXPORT_BYTES = SizeLimit('accelerations of one windowed export (windows x points x samples x 3 axes x 4 bytes)',
                         1, 4_000_000_000, 'bytes')

# --- linear analyses -----------------------------------------------------------------------------------
CAMPBELL_SPEEDS = SizeLimit('motor speeds of a Campbell diagram (one modal solve each)', 2, 200)
MODE_COUNT = SizeLimit('modes to report or track', 1, 500)
FRF_POINTS = SizeLimit('frequencies of an FRF', 2, 100_000)
