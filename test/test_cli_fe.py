"""`loco-vib modal | campbell | frf`: JSON schema, numbers against independent references, PNGs."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla

from loco_vib.cli import main
from paper_shaft import MINIMAL_YAML, assemble_shaft

KINDS = {'bending', 'torsional', 'axial', 'coupled'}
WHIRLS = {'forward', 'backward', 'none'}
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def cli(capsys, *args):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def minimal_file(tmp_path):
    p = tmp_path / 'shaft.yaml'
    p.write_text(MINIMAL_YAML)
    return str(p)


def assert_png(path, min_bytes=10_000):
    assert os.path.exists(path)
    with open(path, 'rb') as f:
        head = f.read(8)
    assert head == PNG_MAGIC
    assert os.path.getsize(path) > min_bytes
    import matplotlib.image as mpimg
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 300
    assert img[..., :3].std() > 0.01           # not a blank canvas


def check_modal_schema(doc, speed):
    assert set(doc) == {'speed_rad_s', 'modes'}
    assert doc['speed_rad_s'] == speed
    freqs = [m['frequency_hz'] for m in doc['modes']]
    assert freqs == sorted(freqs)
    assert min(freqs) >= 0.5
    for m in doc['modes']:
        assert {'frequency_hz', 'damping_ratio', 'kind', 'whirl'} <= set(m)
        assert set(m) <= {'frequency_hz', 'damping_ratio', 'kind', 'whirl', 'family', 'strain_energy'}
        assert m['kind'] in KINDS and m['whirl'] in WHIRLS
        assert isinstance(m['frequency_hz'], float) and isinstance(m['damping_ratio'], float)
        assert 0 <= m['damping_ratio'] < 1
    return np.array(freqs)


def test_modal_json_minimal_shaft_matches_classical_damping(capsys, minimal_file):
    """Free-free shaft at rest, Rayleigh damping only: f_d = f_n·√(1 − ζ²), ζ = α/2ω + βω/2 (classical)."""
    rc, out, err = cli(capsys, 'modal', '--config', minimal_file, '--speed', '0', '--count', '8', '--json')
    assert rc == 0, err
    doc = json.loads(out)
    f = check_modal_schema(doc, 0.0)
    assert len(f) == 8
    # independent reference: the same shaft assembled from the element, undamped eigenvalues
    M, K = assemble_shaft(20)
    wn = np.sqrt(np.clip(sla.eigh(K, M, eigvals_only=True), 0, None))
    wn = wn[wn > 2 * math.pi]                   # drop the 6 rigid-body modes
    w1, w2 = 2 * math.pi * 50.0, 2 * math.pi * 3000.0   # default Rayleigh 2 % at 50 Hz and 3 kHz
    alpha, beta = 2 * 0.02 * w1 * w2 / (w1 + w2), 2 * 0.02 / (w1 + w2)
    zeta = alpha / (2 * wn) + beta * wn / 2
    fd = wn * np.sqrt(1 - zeta ** 2) / (2 * math.pi)
    assert np.allclose(f, fd[:8], rtol=1e-6)
    assert np.allclose([m['damping_ratio'] for m in doc['modes']], zeta[:8], rtol=1e-6)
    kinds = [m['kind'] for m in doc['modes']]
    assert kinds.count('bending') == 6 and 'torsional' in kinds and 'axial' in kinds


def test_modal_json_default_config_via_console_script():
    """The real entry point, default config, paper speed 374 rad/s."""
    script = os.path.join(os.path.dirname(sys.executable), 'loco-vib')
    cmd = [script] if os.path.exists(script) else [sys.executable, '-m', 'loco_vib.cli']
    r = subprocess.run([*cmd, 'modal', '--speed', '374', '--count', '12', '--json'], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    f = check_modal_schema(doc, 374.0)
    assert len(f) == 12
    assert {m['family'] for m in doc['modes']} <= {'rotor', 'suspension'}
    for m in doc['modes']:
        assert sum(m['strain_energy'].values()) == pytest.approx(1.0, abs=1e-5)


def test_modal_table_and_family_filter(capsys):
    rc, out, _ = cli(capsys, 'modal', '--speed', '374', '--count', '5', '--family', 'rotor')
    assert rc == 0
    rows = [ln.split() for ln in out.splitlines()[2:]]
    assert len(rows) == 5 and all(r[5] == 'rotor' for r in rows)
    assert [float(r[1]) for r in rows] == sorted(float(r[1]) for r in rows)


@pytest.mark.parametrize('args, needle', [
    (['modal', '--speed', '-5'], '--speed: must be >= 0 rad/s (motor shaft speed), got -5'),
    (['modal', '--speed', '10', '--count', '0'], '--count: must be >= 1'),
    (['campbell', '--speeds', '0:100'], '--speeds: expected A:B:N'),
    (['campbell', '--speeds', '100:0:5'], '--speeds B: must be > 100 rad/s (above A), got 0'),
    (['campbell', '--speeds', '0:100:1'], '--speeds N: must be >= 2'),
    (['frf', '--speed', '10', '--input', 'wheel_left', '--output', 'wheel_left:z'], '--input: expected POINT:DOF'),
    (['frf', '--speed', '10', '--input', 'wheel_left:z', '--output', 'nowhere:z'], "unknown point 'nowhere'"),
    (['frf', '--speed', '10', '--input', 'wheel_left:w', '--output', 'wheel_left:z'], "unknown DOF 'w'"),
    (['frf', '--speed', '10', '--input', 'wheel_left:z', '--output', 'wheel_left:z', '--fmin', '5', '--fmax', '1'],
     '--fmax: must be > 5 Hz (above --fmin), got 1'),
])
def test_user_errors_are_one_line_exit_2(capsys, args, needle):
    rc, out, err = cli(capsys, *args)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and lines[0].startswith(f'loco-vib {args[0]}: ')


def test_campbell_json_and_plot(capsys, tmp_path):
    png = str(tmp_path / 'campbell.png')
    rc, out, err = cli(capsys, 'campbell', '--speeds', '0:400:5', '--count', '6', '--json', '--plot', png)
    assert rc == 0, err
    doc = json.loads(out)
    assert set(doc) == {'speeds_rad_s', 'modes', 'excitations', 'crossings'}
    speeds = np.array(doc['speeds_rad_s'])
    assert np.allclose(speeds, np.linspace(0, 400, 5))
    assert len(doc['modes']) == 6
    first = [m['frequencies_hz'][0] for m in doc['modes']]
    assert first == sorted(first)
    for m in doc['modes']:
        assert len(m['frequencies_hz']) == 5 and m['kind'] in KINDS
    ex = {e['name']: e for e in doc['excitations']}
    # 1× of each shaft and the mesh line z1·Ω/2π (z1 = 14 on the motor shaft)
    assert np.allclose(ex['gear_mesh mesh']['frequencies_hz'], 14 * speeds / (2 * math.pi))
    assert np.allclose(ex['motor_shaft 1x']['frequencies_hz'], speeds / (2 * math.pi))
    assert np.allclose(ex['axle 1x']['frequencies_hz'], 14 / 63 * speeds / (2 * math.pi))
    assert doc['crossings']
    for c in doc['crossings']:
        order = ex[c['excitation']]['order']
        assert c['frequency_hz'] == pytest.approx(order * c['speed_rad_s'] / (2 * math.pi), rel=1e-9)
        assert 0 <= c['speed_rad_s'] <= 400
        assert c['speed_rpm'] == pytest.approx(c['speed_rad_s'] * 30 / math.pi)
        # the crossing sits between the grid speeds where the mode line changes side of the excitation
        line = np.array(doc['modes'][c['mode']]['frequencies_hz'], float)
        exc = np.array(ex[c['excitation']]['frequencies_hz'])
        k = np.searchsorted(speeds, c['speed_rad_s']) - 1
        k = min(max(k, 0), len(speeds) - 2)
        assert (line[k] - exc[k]) * (line[k + 1] - exc[k + 1]) <= 0
    assert_png(png)


def test_campbell_table(capsys):
    rc, out, _ = cli(capsys, 'campbell', '--speeds', '0:300:2', '--count', '3')
    assert rc == 0
    assert '3 tracked modes over 2 motor speeds' in out
    assert 'gear_mesh mesh (14/rev of the motor)' in out


def test_frf_plot_and_json(capsys, tmp_path):
    png = str(tmp_path / 'frf.png')
    rc, out, err = cli(capsys, 'frf', '--speed', '374', '--input', 'wheel_left:z', '--output', 'bearing_left:z',
                       '--points', '150', '--plot', png)
    assert rc == 0, err
    assert 'max relative difference' in out
    diff = float(out.split('max relative difference')[1].split()[0])
    assert diff < 1e-6
    assert_png(png)
    rc, out, err = cli(capsys, 'frf', '--speed', '374', '--input', 'wheel_left:z', '--output', 'wheel_left:z',
                       '--points', '50', '--fmax', '500', '--json', '--accelerance')
    assert rc == 0, err
    doc = json.loads(out)
    assert doc['units'] == 'm/s²/N' and len(doc['frequencies_hz']) == 50
    assert doc['max_relative_difference'] < 1e-6
    # point accelerance: the phase of a driving-point FRF stays within [0°, 180°] (passive system)
    phase = np.array(doc['direct']['phase_deg'])
    assert np.all((phase > -1.0) | (phase < -179.0))
