"""launch/loco_vib.launch.py, checked statically: this machine has no `launch` package to run it.

Everything the launch file names must exist: the executables as console scripts in setup.py, the
node names as the nodes' own names, every LaunchConfiguration as a declared argument, the
recorder's parameter as a declared recorder parameter, and the default params file.
"""
import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAUNCH = REPO / 'launch' / 'loco_vib.launch.py'


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == name]


def _kw(call, key):
    for kw in call.keywords:
        if kw.arg == key:
            return kw.value
    return None


def _console_scripts():
    text = (REPO / 'setup.py').read_text()
    return dict(re.findall(r"'([\w-]+) = ([\w.]+):main'", text))


def test_launch_file_names_only_what_the_package_provides():
    tree = ast.parse(LAUNCH.read_text())
    scripts = _console_scripts()
    from loco_vib.ros import monitor_node, recorder_node, simulator_node
    names = {'simulator': simulator_node.NODE_NAME, 'monitor': monitor_node.NODE_NAME,
             'recorder': recorder_node.NODE_NAME}
    nodes = _calls(tree, 'Node')
    assert len(nodes) == 4
    for node in nodes:
        assert _kw(node, 'package').value == 'loco_vib'
        exe = _kw(node, 'executable').value
        assert exe in scripts, f'{exe} is not a console script in setup.py'
        if exe == 'loco-vib':       # the multi-axle simulator: `loco-vib sim --axles N`, node names its own
            assert scripts[exe] == 'loco_vib.cli'
            assert [a.value for a in _kw(node, 'arguments').elts[:2]] == ['sim', '--axles']
            assert _kw(node, 'name') is None
            continue
        assert scripts[exe] == f'loco_vib.ros.{exe}_node'
        assert _kw(node, 'name').value == names[exe]
    declared = {c.args[0].value for c in _calls(tree, 'DeclareLaunchArgument')}
    used = {c.args[0].value for c in _calls(tree, 'LaunchConfiguration')}
    assert used <= declared, f'undeclared launch arguments: {used - declared}'
    # the recorder gets its bag directory through the parameter it declares
    rec = next(n for n in nodes if _kw(n, 'executable').value == 'recorder')
    params = _kw(rec, 'parameters').elts[0]
    assert [k.value for k in params.keys] == ['output']
    assert 'output' in {s.name for s in recorder_node.RECORDER_SPECS}
    # the default params file is the package's own (installed to share/ by setup.py; `make colcon-check`
    # checks the installed copies)
    assert "os.path.join(share, 'config', 'simulator.yaml')" in LAUNCH.read_text()
    assert (REPO / 'config' / 'simulator.yaml').exists()


def test_launch_monitor_uses_the_settings_for_simulator_data():
    """The launch file's monitor sees only the simulator: it must run as the README says to on
    simulator data (demod_band resonance and a healthy baseline), as `make demo` does; it ran with the
    defaults (kurtogram, no baseline), and a healthy simulator then shows outer-race alarms (n43)."""
    from loco_vib.ros.monitor_node import MONITOR_SPECS
    from loco_vib.monitor.report import parse_demod_band
    tree = ast.parse(LAUNCH.read_text())
    mon = next(n for n in _calls(tree, 'Node') if _kw(n, 'executable').value == 'monitor')
    params = _kw(mon, 'parameters')
    assert params is not None, 'the monitor gets no parameters'
    values = {k.value: v.value for k, v in zip(params.elts[0].keys, params.elts[0].values)}
    assert values['demod_band'] == 'resonance' and parse_demod_band(values['demod_band']) == 'resonance'
    specs = {s.name: s for s in MONITOR_SPECS}
    assert set(values) <= set(specs)
    for name, value in values.items():         # each a valid start-up value of the node's own parameter
        assert type(value) is type(specs[name].default), name
    assert 0 < values['baseline_windows'] <= specs['baseline_windows'].max
