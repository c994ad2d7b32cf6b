"""The dataset manifest: one row per run, written atomically as CSV (and Parquet when pyarrow is present).

Columns: id, every swept parameter, seed, the labels (fault_kind, fault_location, fault_severity,
fault_unit, fault_onset_s), bag and windows paths (relative to the dataset directory), status
(done | failed | pending), wall_s, worker, error. A manifest on disk is always a complete file: it
is written beside and renamed over the old one, so an interrupt never leaves half a table.
"""
import csv
import io
import os

LABEL_COLUMNS = ('fault_kind', 'fault_location', 'fault_severity', 'fault_unit', 'fault_onset_s')
TAIL_COLUMNS = ('bag', 'windows', 'status', 'wall_s', 'worker', 'error')
CSV_NAME = 'manifest.csv'
PARQUET_NAME = 'manifest.parquet'


def columns(axes):
    return ['id', *axes, 'seed', *LABEL_COLUMNS, *TAIL_COLUMNS]


def new_row(run):
    return {'id': run.id, **run.swept, 'seed': run.seed, **run.labels, 'bag': None, 'windows': None,
            'status': 'pending', 'wall_s': None, 'worker': None, 'error': None}


def mark_done(row, record):
    outputs = record.get('outputs') or {}
    base = f'runs/{row["id"]}'
    row.update(status='done', error=None, wall_s=round(float(record['wall_s']), 3), worker=record.get('worker'),
               bag=base if 'bag' in outputs else None,
               windows=f'{base}/{outputs["windows"]}' if 'windows' in outputs else None)


def mark_failed(row, message, wall_s):
    row.update(status='failed', error=message, wall_s=None if wall_s is None else round(float(wall_s), 3),
               bag=None, windows=None)


def _atomic_write(path, data):
    tmp = f'{path}.tmp-{os.getpid()}'
    with open(tmp, 'wb') as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_manifest(out_dir, axes, rows):
    """Write manifest.csv (and manifest.parquet with pyarrow) for ``rows`` (list of dicts)."""
    cols = columns(axes)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator='\n')
    w.writeheader()
    for r in rows:
        w.writerow({c: ('' if r.get(c) is None else r.get(c)) for c in cols})
    _atomic_write(os.path.join(out_dir, CSV_NAME), buf.getvalue().encode())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    table = pa.table({c: _column(pa, [r.get(c) for r in rows]) for c in cols})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    _atomic_write(os.path.join(out_dir, PARQUET_NAME), sink.getvalue().to_pybytes())


def _column(pa, values):
    """A typed column where the values allow (numbers), else strings."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.bool_())
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        kind = pa.int64() if all(isinstance(v, int) for v in present) else pa.float64()
        return pa.array(values, type=kind)
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def read_manifest(out_dir):
    """Rows of manifest.csv as dicts of strings."""
    with open(os.path.join(out_dir, CSV_NAME), newline='', encoding='utf-8') as f:
        return list(csv.DictReader(f))
