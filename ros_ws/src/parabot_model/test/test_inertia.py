"""Design data -> standard parameters: hand-computed masses and inertias, validation."""

import copy
import math

import numpy as np
from parabot_model.description import ConfigError, default_config_path, parse_description
from parabot_model.inertia import main, parse_design
import pytest
import yaml

RHO = 2700.0
CONFIG_PATH = default_config_path()


def _raw():
    return yaml.safe_load(CONFIG_PATH.read_text())


def _model(raw=None):
    raw = _raw() if raw is None else raw
    return parse_design(parse_description(raw))


def test_masses_match_hand_values_from_thesis_sections():
    """
    Thesis §4.6: M3 = rho pi/4 (L1+L2)(D^2-d^2) = 0.631, M6 = 0.298, M2 = 0.622 kg.

    M5 = rho L1 (a^2-b^2) = 2700 * 0.2 * (0.014^2 - 0.010^2) = 0.0518 kg (thesis prints 0.251, see
    docs/seed-errata.md).
    """
    m = _model()
    tube3 = RHO * math.pi / 4.0 * 0.6 * (0.064 ** 2 - 0.060 ** 2)
    assert tube3 == pytest.approx(0.631, abs=5e-4)
    assert m.bodies[3].mass_kg == pytest.approx(tube3 + 0.6, rel=1e-12)   # + wrist motor
    assert m.bodies[6].mass_kg == pytest.approx(0.298, abs=5e-4)
    assert m.bodies[2].mass_kg == pytest.approx(0.622, abs=5e-4)
    assert m.bodies[5].mass_kg == pytest.approx(0.05184, rel=1e-9)
    assert m.bodies[4].mass_kg == pytest.approx(1.0)
    assert m.bodies[1].mass_kg == pytest.approx(1.2)


def test_first_moments_by_hand():
    m = _model()
    tube3 = RHO * math.pi / 4.0 * 0.6 * (0.064 ** 2 - 0.060 ** 2)
    # body 3 from y = -0.2 to 0.4 (centre 0.1) + 0.6 kg at y = 0.4
    np.testing.assert_allclose(m.bodies[3].first_moment_kg_m, [0.0, tube3 * 0.1 + 0.24, 0.0],
                               atol=1e-15)
    m2 = RHO * 0.4 * (0.074 ** 2 - 0.070 ** 2)
    np.testing.assert_allclose(m.bodies[2].first_moment_kg_m, [m2 * 0.2, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(m.bodies[1].first_moment_kg_m, [0.0, 0.0, 0.0], atol=1e-15)


def test_square_tube_inertia_equals_outer_box_minus_inner_box():
    """
    Check the square tube inertia against an outer box minus an inner box.

    Independent derivation: a square tube is a solid a x a x L bar minus a b x b x L bar;
    solid bar about its own x-end (axis x along the length): Jxx = m (a^2 + a^2)/12,
    Jyy = Jzz = m (a^2/12 + L^2/3).
    """
    a, b, L = 0.074, 0.070, 0.4
    mo, mi = RHO * a * a * L, RHO * b * b * L

    def bar(m, s):
        return np.diag([m * s * s / 6.0, m * (s * s / 12.0 + L * L / 3.0),
                        m * (s * s / 12.0 + L * L / 3.0)])

    np.testing.assert_allclose(_model().bodies[2].inertia_kg_m2, bar(mo, a) - bar(mi, b),
                               rtol=1e-12, atol=1e-15)


def test_hollow_cylinder_inertia_equals_outer_minus_inner_solid_cylinder():
    """
    Check the hollow cylinder inertia of body 3 against an outer minus an inner solid cylinder.

    Body 3: solid cylinders along y3 from -0.2 to 0.4 (L = 0.6, centre 0.1), radius R:
    Jyy = m R^2/2, Jxx = Jzz = m (R^2/4 + L^2/12) + m 0.1^2 about O3; + 0.6 kg at y = 0.4.
    """
    L, c = 0.6, 0.1

    def cyl(R):
        m = RHO * math.pi * R * R * L
        t = m * (R * R / 4.0 + L * L / 12.0 + c * c)
        return np.diag([t, m * R * R / 2.0, t])

    motor = 0.6 * np.diag([0.4 ** 2, 0.0, 0.4 ** 2])
    np.testing.assert_allclose(_model().bodies[3].inertia_kg_m2,
                               cyl(0.032) - cyl(0.030) + motor, rtol=1e-12, atol=1e-15)


def test_lengths_by_name_drive_the_masses():
    raw = _raw()
    raw['lengths_m']['d2'] = 0.5
    m = _model(raw)
    assert m.bodies[2].mass_kg == pytest.approx(RHO * 0.5 * (0.074 ** 2 - 0.070 ** 2))
    assert m.bodies[6].mass_kg == pytest.approx(RHO * 0.5 * (0.026 ** 2 - 0.020 ** 2))


def test_explicit_parameters_override_design():
    raw = _raw()
    raw['design']['standard_parameters'] = {
        'body2': {'mass_kg': 2.0, 'first_moment_kg_m': [0.4, 0.0, 0.0],
                  'inertia_kg_m2': [0.01, 0.0, 0.0, 0.1, 0.0, 0.1]}}
    m = _model(raw)
    assert m.bodies[2].mass_kg == 2.0
    assert m.bodies[2].source == 'explicit'
    np.testing.assert_allclose(m.bodies[2].com_m, [0.2, 0.0, 0.0])
    assert m.bodies[3].source == 'design'


def test_drives_reflected_inertia():
    d = _model().drives['joint2']
    assert d.gear_ratio == 65.5
    assert d.reflected_inertia_kg_m2 == pytest.approx(d.rotor_inertia_kg_m2 * 65.5 ** 2)
    assert d.peak_torque_nm == 9.0


@pytest.mark.parametrize('mutate, message', [
    (lambda d: d['design']['material'].__setitem__('density_kg_m3', -1.0),
     'design.material.density_kg_m3: must be > 0, got -1.0'),
    (lambda d: d['design']['bodies'].__setitem__('body9', {}),
     'design.bodies.body9: unknown body'),
    (lambda d: d['design']['bodies']['body2']['parts'][0].__setitem__('shape', 'sphere'),
     "design.bodies.body2.parts[0].shape: unknown shape 'sphere'"),
    (lambda d: d['design']['bodies']['body2']['parts'][0].__setitem__('inner_m', 0.08),
     'design.bodies.body2.parts[0].inner_m: must be < outer_m = 0.074, got 0.08'),
    (lambda d: d['design']['bodies']['body3']['parts'][0].__setitem__('to_m', 'd9'),
     "design.bodies.body3.parts[0].to_m: unknown length name 'd9'"),
    (lambda d: d['design']['drives'].__setitem__('joint3', {}),
     "design.drives.joint3: unknown motor joint 'joint3'"),
    (lambda d: d['design']['drives']['joint5'].__setitem__('gear_ratio', float('nan')),
     'design.drives.joint5.gear_ratio: must be finite, got nan'),
    (lambda d: d['design']['drives']['joint4'].pop('peak_torque_nm'),
     'design.drives.joint4.peak_torque_nm: missing key'),
    (lambda d: d['design']['standard_parameters'].__setitem__(
        'body3', {'mass_kg': 1.0, 'first_moment_kg_m': [0, 0, 0],
                  'inertia_kg_m2': [1.0, 0, 0, 0.1, 0, 0.1]}),
     'design.standard_parameters.body3: not a physical rigid body'),
    (lambda d: d.pop('design'), 'design: missing section'),
])
def test_bad_design_names_field_and_value(mutate, message):
    raw = copy.deepcopy(_raw())
    mutate(raw)
    with pytest.raises(ConfigError) as err:
        _model(raw)
    assert message in str(err.value)


def test_command_prints_table(capsys):
    assert main([str(CONFIG_PATH)]) == 0
    out = capsys.readouterr().out
    assert 'Khalil standard parameters' in out
    assert 'forearm_tube' in out and 'joint4' in out


def test_command_reports_bad_file(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: [unclosed\n')
    assert main([str(bad)]) == 2
    assert 'malformed YAML' in capsys.readouterr().err


def test_urdf_inertials_feed_the_urdf_hook():
    """
    Check that the URDF inertials give back the standard parameters and feed urdf_string.

    link j = body j: mass, centre of mass, inertia about it; back to J about O_j by
    Huygens-Steiner gives the standard parameters; urdf_string accepts them.
    """
    import xml.etree.ElementTree as ET
    from parabot_model.inertia import urdf_inertials
    from parabot_model.urdf import urdf_string
    raw = _raw()
    m = _model(raw)
    spec = urdf_inertials(m)
    assert set(spec) == {'link1', 'link2', 'link3', 'link4', 'link5', 'link6'}
    for j in range(1, 7):
        s = spec[f'link{j}']
        ixx, ixy, ixz, iyy, iyz, izz = s['inertia']
        Jc = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        c = np.array(s['com'])
        J = Jc + s['mass'] * (c @ c * np.eye(3) - np.outer(c, c))
        np.testing.assert_allclose(J, m.bodies[j].inertia_kg_m2, atol=1e-15)
        np.testing.assert_allclose(s['mass'] * c, m.bodies[j].first_moment_kg_m, atol=1e-15)
    root = ET.fromstring(urdf_string(parse_description(raw), inertials=spec))
    masses = {link.get('name'): float(link.find('inertial/mass').get('value'))
              for link in root.iter('link') if link.find('inertial') is not None}
    assert masses['link3'] == pytest.approx(m.bodies[3].mass_kg)
    assert sum(masses.values()) == pytest.approx(m.total_mass_kg)
