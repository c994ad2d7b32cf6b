"""Band catalogue: bearing kinematics against published values, gear frequencies, config reading."""
import math

import pytest

from loco_vib.monitor.bands import (BAND_NAMES, BearingGeometry, CatalogueInputs, GearGeometry, band_frequencies,
                                    band_specs, catalogue_inputs_from_config)

INCH = 0.0254


def test_cwru_6205_bearing_orders():
    # CWRU drive-end SKF 6205-2RS: 9 balls, d = 0.3126 in, D = 1.537 in; published multiples of the
    # shaft rate: FTF 0.39828, BPFO 3.5848, BPFI 5.4152, BSF 2.357 (CWRU bearing data centre)
    b = BearingGeometry(rollers=9, roller_diameter_m=0.3126 * INCH, pitch_diameter_m=1.537 * INCH, contact_angle_deg=0)
    # (published values carry 4–5 digits: relative agreement 1e-4)
    assert b.ftf_order == pytest.approx(0.39828, rel=1e-4)
    assert b.bpfo_order == pytest.approx(3.5848, rel=1e-4)
    assert b.bpfi_order == pytest.approx(5.4152, rel=1e-4)
    assert b.bsf_order == pytest.approx(2.357, abs=1e-3)


def test_contact_angle_and_identities():
    b = BearingGeometry(rollers=16, roller_diameter_m=0.331 * INCH, pitch_diameter_m=2.815 * INCH,
                        contact_angle_deg=15.17)
    # IMS Rexnord ZA-2115 at 2000 rpm (condition_monitoring.md §2): FTF 14.8, BPFO 236.4, BPFI 296.9 Hz
    fr = 2000 / 60
    assert b.ftf_order * fr == pytest.approx(14.8, abs=0.05)
    assert b.bpfo_order * fr == pytest.approx(236.4, abs=0.3)
    assert b.bpfi_order * fr == pytest.approx(296.9, abs=0.3)
    # BPFO + BPFI = N (outer ring fixed), BPFO = N·FTF
    assert b.bpfo_order + b.bpfi_order == pytest.approx(16)
    assert b.bpfo_order == pytest.approx(16 * b.ftf_order)


def test_drivetrain_frequencies_at_3200_rpm():
    inputs = CatalogueInputs()
    axle_hz = 3200 / 60 * 14 / 63
    f = band_frequencies(inputs, axle_hz)
    assert set(f) == set(BAND_NAMES)
    assert f['gear_mesh'] == pytest.approx(14 * 3200 / 60)           # 746.7 Hz
    assert f['gear_mesh_2x'] == pytest.approx(2 * 14 * 3200 / 60)
    assert f['gear_mesh_3x'] == pytest.approx(3 * 14 * 3200 / 60)
    assert f['gear_sidebands'] == pytest.approx(3200 / 60)            # pinion spacing
    assert f['wheel_flat'] == pytest.approx(axle_hz)
    assert f['bearing_resonance'] == pytest.approx(7717 / (2 * math.pi))
    # NJ2232-class numbers of condition_monitoring.md §2 (d = 34 mm, D = 225 mm, 17 rollers):
    # FTF ≈ 5.0, BPFO ≈ 85.6, BPFI ≈ 115.9, 2×BSF ≈ 77 Hz at the max axle speed
    assert f['bearing_cage'] == pytest.approx(5.03, abs=0.02)
    assert f['bearing_outer_race'] == pytest.approx(85.6, abs=0.2)
    assert f['bearing_inner_race'] == pytest.approx(115.9, abs=0.2)
    assert f['bearing_roller'] == pytest.approx(77.0, abs=0.4)


def test_gear_geometry_common_period():
    g = GearGeometry(14, 63)
    assert g.common_period_revs == 2          # gcd 7: 2 axle revolutions = 9 pinion revolutions
    assert g.pinion_order == pytest.approx(4.5)
    assert GearGeometry(13, 60).common_period_revs == 13


def test_specs_terms_cover_harmonics_and_sidebands():
    specs = band_specs(CatalogueInputs())
    inner = specs['bearing_inner_race']
    orders = sorted(t.order(inner.order) for t in inner.terms)
    bpfi = inner.order
    assert orders == pytest.approx(sorted([bpfi, 2 * bpfi, 3 * bpfi, bpfi - 1, bpfi + 1, 2 * bpfi - 1, 2 * bpfi + 1]))
    sb = specs['gear_sidebands']
    assert len(sb.terms) == 18 and all(not t.slips for t in sb.terms)


@pytest.mark.parametrize('kwargs, msg', [
    (dict(rollers=2), 'rollers'),
    (dict(roller_diameter_m=0.3, pitch_diameter_m=0.2), 'roller_diameter_m'),
    (dict(contact_angle_deg=95), 'contact_angle_deg'),
])
def test_bad_geometry_is_refused(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        BearingGeometry(**kwargs)


def test_catalogue_from_default_config():
    from loco_vib.config.loader import default_config_path, load_config
    cfg = load_config(default_config_path())
    ci = catalogue_inputs_from_config(cfg)
    axle = next(s for s in cfg.shafts if s.name == 'axle')
    brg = next(c for c in axle.components if c.kind == 'bearing')
    assert ci.bearing.rollers == brg.rollers
    assert ci.bearing.roller_diameter_m == brg.roller_diameter
    assert ci.bearing.pitch_diameter_m == brg.pitch_diameter
    assert ci.bearing.contact_angle_deg == brg.contact_angle_deg
    assert (ci.gear.pinion_teeth, ci.gear.gear_teeth) == (14, 63)
    assert ci.axle_per_motor == pytest.approx(abs(axle.speed_ratio))
    # a measurement point naming a bearing is accepted, a wheel is not a bearing
    assert catalogue_inputs_from_config(cfg, 'bearing_right').bearing.rollers == brg.rollers
    with pytest.raises(ValueError, match='wheel_left'):
        catalogue_inputs_from_config(cfg, 'wheel_left')


def test_catalogue_from_dict_config_with_other_ratio():
    cfg = {'shafts': [
        {'name': 'm', 'speed_ratio': 1.0, 'components': [{'kind': 'gear', 'name': 'p', 'teeth': 17}]},
        {'name': 'a', 'speed_ratio': -0.25, 'components': [
            {'kind': 'gear', 'name': 'g', 'teeth': 68}, {'kind': 'wheel', 'name': 'w'},
            {'kind': 'bearing', 'name': 'b', 'rollers': 20, 'roller_diameter': 0.03, 'pitch_diameter': 0.2,
             'contact_angle_deg': 12.0, 'rows': 2}]}],
        'meshes': [{'name': 'mesh', 'pinion': 'p', 'gear': 'g'}]}
    ci = catalogue_inputs_from_config(cfg, resonance_bandwidth_hz=600.0)
    assert ci.gear.mesh_order == 68 and ci.gear.pinion_order == pytest.approx(4.0)
    assert ci.axle_per_motor == pytest.approx(0.25)
    assert ci.bearing.rollers == 20 and ci.resonance_bandwidth_hz == 600.0
