"""Run a DatasetSpec on Dask: one task per run, a LocalCluster by default or an existing scheduler.

Runs already done (by content, see runner.check_done) are skipped. The rest are submitted with
``retries`` extra attempts; a run still failing is recorded as failed and the sweep goes on. A worker
that dies mid-run (killed, out of memory) has its run rescheduled by the Dask scheduler elsewhere
(up to distributed.scheduler.allowed-failures times, then the run is recorded as failed). The
manifest is rewritten atomically as runs finish and once more on exit, Ctrl-C included.
"""
import fcntl
import logging
import os
import shutil
import sys
import time
import warnings

from ..outputs import output_directory
from . import manifest as mf
from .runner import TMP_DIR, RunError, check_done, run_task

# Environment of LocalCluster worker processes: one compute thread each, and no statistical profiler
# (its thread would take the GIL from the run every 10 ms; nothing here reads its profiles).
WORKER_ENV = {'OMP_NUM_THREADS': '1', 'OPENBLAS_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1',
              'NUMBA_NUM_THREADS': '1', 'DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED': 'False'}
FLUSH_PERIOD_S = 1.0


class SweepError(RuntimeError):
    """The sweep cannot start (directory in use, no scheduler at the address)."""


class Progress:
    """One stderr line: a bar, runs done of total, failures, skipped and the ETA."""

    def __init__(self, total, skipped, stream=sys.stderr, enabled=True):
        self.total, self.skipped, self.stream, self.enabled = total, skipped, stream, enabled
        self.done = self.failed = 0
        self.t0 = time.perf_counter()

    def update(self, ok):
        self.done += ok
        self.failed += not ok
        self.draw()

    def draw(self):
        if not self.enabled:
            return
        finished = self.skipped + self.done + self.failed
        todo = self.total - self.skipped
        ran = self.done + self.failed
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / ran * (todo - ran) if ran else float('nan')
        frac = finished / self.total if self.total else 1.0
        bar = '#' * int(30 * frac)
        eta_text = '--:--' if eta != eta else f'{int(eta) // 60:02d}:{int(eta) % 60:02d}'
        self.stream.write(f'\r[{bar:<30}] {finished}/{self.total} runs  {self.failed} failed  '
                          f'{self.skipped} skipped  ETA {eta_text}')
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write('\n')
            self.stream.flush()


def _lock(out_dir):
    """An exclusive lock on DIR/.lock for the sweep's lifetime (two sweeps must not share runs/.tmp)."""
    f = open(os.path.join(out_dir, '.lock'), 'w')
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise SweepError(f'{out_dir}: another loco-vib dataset is running in this directory') from None
    return f


def _client(workers, scheduler):
    """(Client, cluster or None): connected to ``scheduler`` or to a new LocalCluster of ``workers``."""
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout='10s'), None
        except (OSError, TimeoutError) as exc:
            raise SweepError(f'--scheduler {scheduler}: cannot connect ({exc})') from None
    with warnings.catch_warnings():
        # no dashboard, but the scheduler's HTTP routes still try port 8787 and warn in four lines when
        # another Dask cluster holds it (then take a free port): noise on a --quiet run
        warnings.filterwarnings('ignore', message='Port 8787 is already in use', category=UserWarning)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR, env=WORKER_ENV)
    return Client(cluster), cluster


def run_sweep(spec, out_dir, *, workers=2, scheduler=None, progress=True):
    """Run every not-yet-done run of ``spec`` into ``out_dir``; returns {'done', 'failed', 'skipped', 'total'}."""
    out_dir = os.path.abspath(out_dir)
    output_directory(os.path.join(out_dir, 'runs'))      # OutputError (one line) on a file or a read-only parent
    lock = _lock(out_dir)
    scratch = os.path.join(out_dir, 'runs', TMP_DIR)   # left by killed workers; ours while we hold the lock
    try:
        shutil.rmtree(scratch, ignore_errors=True)
        rows = {run.id: mf.new_row(run) for run in spec.runs}
        todo = []
        for run in spec.runs:
            record = check_done(out_dir, run)
            if record is None:
                todo.append(run)
            else:
                mf.mark_done(rows[run.id], record)

        def flush():
            mf.write_manifest(out_dir, spec.axes, list(rows.values()))

        flush()
        bar = Progress(len(spec.runs), len(spec.runs) - len(todo), enabled=progress)
        bar.draw()
        try:
            if todo:
                _execute(spec, todo, rows, out_dir, workers, scheduler, bar, flush)
        finally:
            for run in todo:    # interrupted: runs a worker finished after the last result we saw
                if rows[run.id]['status'] == 'pending' and (record := check_done(out_dir, run)) is not None:
                    mf.mark_done(rows[run.id], record)
            flush()
            bar.close()
            shutil.rmtree(scratch, ignore_errors=True)
        return {'total': len(spec.runs), 'skipped': len(spec.runs) - len(todo), 'done': bar.done,
                'failed': bar.failed}
    finally:
        lock.close()


def _execute(spec, todo, rows, out_dir, workers, scheduler, bar, flush):
    from dask.distributed import as_completed
    client, cluster = _client(workers, scheduler)
    futures = []
    try:
        futures = [client.submit(run_task, run.task, out_dir, key=f'loco-vib-run-{run.id}', retries=spec.retries,
                                 pure=False) for run in todo]
        last = time.monotonic()
        for fut in as_completed(futures):
            rid = fut.key[len('loco-vib-run-'):]
            if fut.status == 'finished':
                mf.mark_done(rows[rid], fut.result())
                bar.update(True)
            else:
                exc = fut.exception()
                if isinstance(exc, RunError):
                    mf.mark_failed(rows[rid], exc.message, exc.wall_s)
                else:   # KilledWorker (the run took down its worker too often) or a scheduler error
                    mf.mark_failed(rows[rid], ' '.join(f'{type(exc).__name__}: {exc}'.split())[:500], None)
                bar.update(False)
            if time.monotonic() - last >= FLUSH_PERIOD_S:
                flush()
                last = time.monotonic()
    finally:
        if futures:
            client.cancel(futures)
        client.close()
        if cluster is not None:
            cluster.close()
