"""`loco-vib` run as a separate process, as the console script runs it: one definition of that call
for the tests.

Not ``python -m loco_vib.cli``: that imports cli.py twice (once as ``__main__``), so a CommandError
raised by the one copy no longer matches the other's ``except`` clause."""
import os
import subprocess
import sys

CLI = [sys.executable, '-c', 'import sys; from loco_vib.cli import main; sys.exit(main(sys.argv[1:]))']


def run_cli(*args, timeout=600, env=None, **kw):
    """CompletedProcess of ``loco-vib ARGS`` (stdout/stderr captured as text; matplotlib headless)."""
    env = dict(os.environ if env is None else env)
    env.setdefault('MPLBACKEND', 'Agg')
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env, **kw)


def one_line(r, command):
    """The single stderr line of a refused ``loco-vib COMMAND`` run (exit 2, no traceback)."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert 'Traceback' not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'loco-vib {command}: '), r.stderr
    return lines[0]
