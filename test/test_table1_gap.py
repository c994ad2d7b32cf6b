"""The Table 1 gap argument (loco_vib.analysis.table1_gap): a rotor mode between 90.24 and 141.97 Hz rules the
match out, and the calibrated model has one there, the axle's horizontal bending.

The argument is checked by brute force against the match rule itself (the first five rotor modes each
within 5 % of Table 1), on random mode sets that share nothing with the model."""
import math

import numpy as np
import pytest

from loco_vib.analysis.calibration import PARAMETERS, TABLE1_HZ, TABLE1_MOTOR_SPEED
from loco_vib.analysis.modal import modal_analysis
from loco_vib.analysis.table1_gap import GAP_HZ, evaluate, gap_intrusion
from loco_vib.config import default_config_path, load_config
from loco_vib.model.assembly import build_model
from loco_vib.model.static import solve_static


def _matches_table1(rotor_hz):
    first = np.sort(rotor_hz)[:5]
    return len(first) == 5 and bool(np.all(np.abs(first / TABLE1_HZ - 1) <= 0.05))


def test_gap_edges_are_table1_modes_3_and_4_at_5_percent():
    assert GAP_HZ[0] == pytest.approx(540.0 / (2 * math.pi) * 1.05, rel=1e-12)     # 90.24 Hz
    assert GAP_HZ[1] == pytest.approx(939.0 / (2 * math.pi) * 0.95, rel=1e-12)     # 141.97 Hz


def test_a_mode_in_the_gap_rules_the_match_out_and_only_then_is_the_intrusion_positive():
    rng = np.random.default_rng(3)
    matched = with_gap_mode = 0
    for _ in range(20000):
        modes = TABLE1_HZ * (1 + rng.uniform(-0.06, 0.06, 5))
        extra = rng.uniform(40.0, 200.0, rng.integers(0, 3))
        rotor = np.concatenate([modes, extra])
        in_gap = np.any((rotor > GAP_HZ[0]) & (rotor < GAP_HZ[1]))
        assert (gap_intrusion(rotor) > 0) == in_gap
        if in_gap:
            with_gap_mode += 1
            assert not _matches_table1(rotor), np.sort(rotor)
        matched += _matches_table1(rotor)
    assert matched > 100 and with_gap_mode > 1000      # both cases were drawn often


def test_gap_intrusion_is_the_log_distance_to_the_nearer_edge():
    assert gap_intrusion([]) == 0.0
    assert gap_intrusion([50.0, 85.0, 150.0, 161.0]) == 0.0
    assert gap_intrusion([100.0]) == pytest.approx(math.log(100.0 / GAP_HZ[0]))
    assert gap_intrusion([140.0, 100.0]) == pytest.approx(math.log(GAP_HZ[1] / 140.0) + math.log(100.0 / GAP_HZ[0]))


def test_the_calibrated_point_has_its_axle_bending_in_the_gap():
    cfg = load_config(default_config_path())
    bend, box_mass, rotor = evaluate(cfg, [p.get(cfg) for p in PARAMETERS])
    model = build_model(cfg)
    modes = modal_analysis(model, TABLE1_MOTOR_SPEED, count=5, operating_point=solve_static(model), family='rotor')
    # the picked bending is the third rotor mode, the one Table 1's 85.94 Hz is compared with (evaluate() ties
    # the box mass afresh, the config holds it rounded to 0.1 kg: 1e-4)
    assert bend == pytest.approx(modes[2].frequency_hz, rel=1e-4)
    assert GAP_HZ[0] < bend < GAP_HZ[1]
    assert rotor[:5] == pytest.approx([m.frequency_hz for m in modes], rel=1e-4)
    assert box_mass == pytest.approx(cfg.component('bearing_left')[1].housing_mass, rel=1e-3)
    assert gap_intrusion(rotor) >= math.log(min(bend / GAP_HZ[0], GAP_HZ[1] / bend)) > 0.1


def test_the_global_fits_objective_at_the_calibrated_point_is_mode_3s_error():
    """The worst of the five |ln f/f_Table1| there is mode 3's +45.7 % (ln 1.457 = 0.376), as the modal
    analysis and the README's table give it."""
    from loco_vib.analysis.table1_gap import _Box, worst_table1_error
    cfg = load_config(default_config_path())
    z = _Box().unit(np.array([p.get(cfg) for p in PARAMETERS]))
    model = build_model(cfg)
    modes = modal_analysis(model, TABLE1_MOTOR_SPEED, count=5, operating_point=solve_static(model), family='rotor')
    third = modes[2].frequency_hz
    assert worst_table1_error(z, cfg) == pytest.approx(math.log(third / TABLE1_HZ[2]), rel=1e-4)
    assert math.exp(worst_table1_error(z, cfg)) - 1 == pytest.approx(0.457, abs=0.002)
