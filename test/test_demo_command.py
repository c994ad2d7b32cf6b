"""`loco-vib demo` without the ROS graph: its error messages name the log files the nodes really write
(the message used to name bags/demo_simulator.log whatever --out said)."""
import os
import subprocess
import sys

from loco_vib.commands import demo


def test_simulator_timeout_names_the_log_next_to_out(tmp_path):
    out = tmp_path / 'elsewhere' / 'run1'
    msg = demo.simulator_timeout_message(str(out))
    assert msg == f'the simulator did not come up within 60 s (see {tmp_path / "elsewhere" / "demo_simulator.log"})'
    assert 'bags/demo_simulator.log' not in msg


def test_relative_out_and_trailing_slash(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    expected = os.path.join(str(tmp_path), 'data', 'demo_simulator.log')
    assert demo.simulator_timeout_message('data/bag').endswith(f'(see {expected})')
    assert demo.simulator_timeout_message('data/bag/').endswith(f'(see {expected})')
    assert demo.simulator_timeout_message('bags/demo').endswith(
        f'(see {os.path.join(str(tmp_path), "bags", "demo_simulator.log")})')


def test_the_named_log_is_the_file_the_node_output_goes_to(tmp_path):
    """Start stand-in 'nodes' the way the demo starts its nodes; the file the message names holds the
    simulator's output."""
    out = str(tmp_path / 'run1')
    commands = {key: [sys.executable, '-c', f'print("{key} says hello")']
                for key in ('simulator', 'monitor', 'recorder')}
    procs, logs = {}, {}
    try:
        demo._start_nodes(commands, dict(os.environ), out, procs, logs)
        for p in procs.values():
            p.wait(timeout=60)
    finally:
        demo._stop_nodes(procs, logs)
    named = demo.simulator_timeout_message(out).rsplit('(see ', 1)[1].rstrip(')')
    with open(named) as f:
        assert f.read() == 'simulator says hello\n'
    assert sorted(os.listdir(tmp_path)) == ['demo_monitor.log', 'demo_recorder.log', 'demo_simulator.log']
    assert all(isinstance(p, subprocess.Popen) and p.returncode == 0 for p in procs.values())


class _Board:
    """A stand-in for the demo's board: simulation time advancing by ``step_s`` per spin."""

    def __init__(self, step_s, ready_from_s=0.0):
        self.t, self.step_s, self.ready_from_s, self.printed = 0.0, step_s, ready_from_s, 0

    def sim_time_s(self):
        return self.t

    def monitor_ready(self):
        return self.t >= self.ready_from_s

    def print_if_changed(self, now):
        self.printed += 1


class _Executor:
    def __init__(self, board):
        self.board = board

    def spin_once(self, timeout_sec):
        self.board.t += self.board.step_s


class _Client:
    def __init__(self, board):
        self.board, self.calls = board, []

    def set(self, values):
        self.calls.append((self.board.t, dict(values)))
        return [(next(iter(values)), True, '')]


def _args(duration, fault_at):
    import argparse
    return argparse.Namespace(duration=duration, fault_at=fault_at, out='bags/demo')


def test_fault_waits_for_the_baseline_and_is_injected_once(capsys):
    board = _Board(step_s=0.5, ready_from_s=7.0)
    client = _Client(board)
    demo._watch(_args(10.0, 3.0), client, _Executor(board), {}, board, ('fault.x', 0.1))
    assert client.calls == [(7.0, {'fault.x': 0.1})]       # at 3 s the monitor was still learning
    out = capsys.readouterr().out
    assert out.count('still learning its baseline') == 1 and '>>> set fault.x = 0.1: accepted' in out


def test_a_simulator_that_does_not_advance_stops_the_demo(monkeypatch):
    import pytest
    from loco_vib.cli import CommandError
    monkeypatch.setattr(demo, 'SIMULATOR_TIMEOUT_S', 0.2)
    monkeypatch.setattr(demo, 'WALL_TIME_FACTOR', 0.1)
    board = _Board(step_s=0.0)
    with pytest.raises(CommandError, match=r'^--duration 2 s of simulation time not reached in \d+ s of wall time '
                                           r'\(reached 0\.0 s; the limit is 0\.1x --duration \+ 0\.2 s\)'):
        demo._watch(_args(2.0, 1.0), _Client(board), _Executor(board), {}, board, ('fault.x', 0.1))


def test_printed_commands_are_relative_below_the_working_directory(monkeypatch, tmp_path):
    """`replay it: .venv/bin/loco-vib replay …` in a clone; an absolute path from anywhere else."""
    _bin = demo._bin
    bin_dir = os.path.dirname(sys.executable)
    assert os.path.exists(os.path.join(bin_dir, 'loco-vib'))          # installed beside this Python
    monkeypatch.chdir(os.path.dirname(bin_dir))
    assert _bin('loco-vib') == os.path.join(os.path.basename(bin_dir), 'loco-vib')
    monkeypatch.chdir(tmp_path)
    assert _bin('loco-vib') == os.path.join(bin_dir, 'loco-vib')
