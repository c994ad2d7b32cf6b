"""One dataset run on a worker, and the content check that decides whether a run is already done.

A run is written into ``DIR/runs/.tmp/<id>.<pid>/<id>/`` and renamed to ``DIR/runs/<id>/`` only when
complete, its ``run.json`` (written last) listing every output file with its size and sha256. A run
counts as done when ``run.json`` carries the same key (config, settings, options, seed) and every
listed file has that content: a half-written or stale directory is redone, never trusted.
"""
import hashlib
import json
import os
import shutil
import socket
import time

RUN_FILE = 'run.json'
TMP_DIR = '.tmp'


class RunError(Exception):
    """A run that failed on its worker: args = (one-line message, wall time s)."""

    def __init__(self, message, wall_s):
        super().__init__(message, wall_s)
        self.message, self.wall_s = message, wall_s

    def __str__(self):
        return self.message


def sha256_file(path, chunk=1 << 20):
    h = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(chunk), b''):
            h.update(block)
    return h.hexdigest()


def run_dir(root, rid):
    return os.path.join(root, 'runs', rid)


def check_done(root, run):
    """The run's ``run.json`` dict when its outputs are present and intact, else None."""
    path = os.path.join(run_dir(root, run.id), RUN_FILE)
    try:
        with open(path, encoding='utf-8') as f:
            record = json.load(f)
    except (OSError, ValueError):
        return None
    if record.get('id') != run.id or record.get('key') != json.loads(json.dumps(run.key, default=str)):
        return None
    files = record.get('files') or {}
    for kind in run.task['outputs']:
        if not record.get('outputs', {}).get(kind):
            return None
    for rel, meta in files.items():
        full = os.path.join(run_dir(root, run.id), rel)
        try:
            if os.path.getsize(full) != meta['bytes'] or sha256_file(full) != meta['sha256']:
                return None
        except OSError:
            return None
    return record


def _single_thread():
    """One compute thread per worker process (the nanny sets the BLAS variables; numba is set here)."""
    try:
        import numba
        numba.set_num_threads(1)
    except (ImportError, ValueError):
        pass


def _simulate(task, bag_dir):
    """The offline run, through the same function `loco-vib simulate` uses."""
    from ..sim.offline_bag import simulate_bag
    from ..config import parse_config
    opts = task['options']
    config = parse_config(task['config_data'], source=task['config_name'])
    if task.get('scenario_data') is not None:
        from ..sim.scenario import parse_scenario
        return simulate_bag(config, bag_dir, opts['duration_s'], scenario=parse_scenario(task['scenario_data']),
                            seed=task['seed'], sample_rate_hz=opts['sample_rate_hz'], block_size=opts['block_size'],
                            start_time_ns=opts['start_time_ns'])
    return simulate_bag(config, bag_dir, opts['duration_s'], changes=task['changes'],
                        faults=[tuple(f) for f in task['faults']], seed=task['seed'],
                        sample_rate_hz=opts['sample_rate_hz'], block_size=opts['block_size'],
                        start_time_ns=opts['start_time_ns'])


def _write_outputs(task, work, final_name):
    """Simulate into ``work/final_name`` (bag) and export windows; returns (summary, outputs)."""
    from .windows import bag_windows, write_windows
    out = os.path.join(work, final_name)
    keep_bag = 'bag' in task['outputs']
    bag_dir = out if keep_bag else os.path.join(work, 'scratch', final_name)
    summary = _simulate(task, bag_dir)
    outputs = {}
    if keep_bag:
        outputs['bag'] = '.'
    if 'windows' in task['outputs']:
        os.makedirs(out, exist_ok=True)
        name = f'windows.{task["window_format"]}'
        write_windows(bag_windows(bag_dir, task['window_s']), os.path.join(out, name))
        outputs['windows'] = name
    if not keep_bag:
        shutil.rmtree(os.path.join(work, 'scratch'))
    return summary, outputs


def run_task(task, root):
    """Run one dataset task on this worker; returns the run record. Raises RunError on any failure."""
    _single_thread()
    rid = task['id']
    t0, cpu0 = time.perf_counter(), time.process_time()
    work = os.path.join(root, 'runs', TMP_DIR, f'{rid}.{os.getpid()}')
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    try:
        summary, outputs = _write_outputs(task, work, rid)
        out = os.path.join(work, rid)
        files = {}
        for dirpath, _dirs, names in os.walk(out):
            for n in names:
                full = os.path.join(dirpath, n)
                files[os.path.relpath(full, out)] = {'bytes': os.path.getsize(full), 'sha256': sha256_file(full)}
        record = {'id': rid, 'key': task['key'], 'outputs': outputs, 'files': files,
                  'settings': summary['settings'], 'seed': task['seed'],
                  'wall_s': time.perf_counter() - t0, 'cpu_s': time.process_time() - cpu0, 'worker': f'{socket.gethostname()}:{os.getpid()}',
                  'simulated_s': summary['duration_s'], 'messages': summary['messages'],
                  'finished_unix_s': time.time()}
        with open(os.path.join(out, RUN_FILE), 'w', encoding='utf-8') as f:
            json.dump(record, f, indent=1, sort_keys=True, default=str)
        _publish(out, run_dir(root, rid))
        return record
    except Exception as exc:
        text = ' '.join(f'{type(exc).__name__}: {exc}'.split())[:500]
        raise RunError(text, time.perf_counter() - t0) from None
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _publish(src, dst):
    """Move a finished run into place; a stale or half-written one there is replaced."""
    if os.path.exists(dst):
        shutil.rmtree(dst)
    os.rename(src, dst)
