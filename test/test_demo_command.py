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
