"""The healthy-baseline file: what ``loco-vib analyze --save-baseline`` writes and ``analyze
--baseline``, ``score --baseline`` and the monitor node's ``baseline_file`` parameter read.

JSON ``{"bag": <absolute path of the healthy bag>, "points": {<point>: Baseline.to_dict()}}``
(loco_vib.monitor.streaming.Baseline: speed_step, quantile, bins). NaN and inf levels are written
as null (JSON has neither).
"""
import json
import math
import os

import numpy as np

from loco_vib.monitor.streaming import Baseline


class BaselineFileError(ValueError):
    """A baseline file that cannot be read or written: ``<path>: <what is wrong>``."""


def json_safe(o):
    """``o`` with NaN/inf floats as None and numpy scalars as Python numbers (dicts, lists, tuples
    followed), so that ``json.dump`` writes standard JSON."""
    if isinstance(o, dict):
        return {k: json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [json_safe(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, (np.floating, np.integer)):
        return json_safe(o.item())
    return o


def frozen_baselines(baselines):
    """{point: Baseline dict} from {point: Baseline} learning one: each frozen, then to_dict()."""
    out = {}
    for point, baseline in baselines.items():
        baseline.freeze()
        out[point] = baseline.to_dict()
    return out


def write_baselines(path, bag, baselines):
    """Write {point: Baseline} (frozen here) learnt from the bag at ``bag`` as a baseline file at ``path``.
    Raises BaselineFileError when the file cannot be written."""
    doc = {'bag': os.path.abspath(bag), 'points': frozen_baselines(baselines)}
    try:
        with open(path, 'w') as f:
            json.dump(json_safe(doc), f, indent=1)
    except OSError as exc:
        raise BaselineFileError(f'{path}: cannot write: {exc.strerror or exc}') from None


def read_baselines(path):
    """{point: Baseline dict} of the baseline file at ``path``. Raises BaselineFileError (one line
    naming the file) when it is missing or unreadable, not JSON, or has no 'points' mapping of point
    names to baseline objects, or a baseline whose contents Baseline.from_dict refuses."""
    doc = _load_json(path)
    if not isinstance(doc, dict):
        raise BaselineFileError(f"{path}: expected a JSON object with 'points', got {_kind(doc)}")
    if 'points' not in doc:
        raise BaselineFileError(f"{path}: no 'points' (the {{point: baseline}} that "
                                '`loco-vib analyze --save-baseline` writes)')
    points = doc['points']
    if not isinstance(points, dict):
        raise BaselineFileError(f"{path}: 'points' must map point names to baseline objects, got {_kind(points)}")
    for point, baseline in points.items():
        if not isinstance(baseline, dict):
            raise BaselineFileError(f'{path}: points.{point} must be a baseline object, got {_kind(baseline)}')
        try:
            Baseline.from_dict(baseline)          # the layout's one definition checks the contents
        except ValueError as exc:
            raise BaselineFileError(f'{path}: points.{point}.{exc}') from None
    return points


def _load_json(path):
    try:
        with open(path, 'rb') as f:
            return json.load(f)
    except FileNotFoundError:
        raise BaselineFileError(f'{path}: file not found') from None
    except IsADirectoryError:
        raise BaselineFileError(f'{path}: is a directory, not a baseline JSON file') from None
    except OSError as exc:
        raise BaselineFileError(f'{path}: cannot read: {exc.strerror or exc}') from None
    except UnicodeDecodeError as exc:
        raise BaselineFileError(f'{path}: not JSON: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset '
                                f'{exc.start})') from None
    except ValueError as exc:            # json.JSONDecodeError, or an integer of 5000 digits
        raise BaselineFileError(f'{path}: not JSON: ' + ' '.join(str(exc).split())) from None
    except RecursionError:
        raise BaselineFileError(f'{path}: not JSON: nested too deeply') from None


def _kind(value):
    return {dict: 'an object', list: 'a list', str: 'a string', bool: 'a boolean', type(None): 'null'}.get(
        type(value), 'a number')
