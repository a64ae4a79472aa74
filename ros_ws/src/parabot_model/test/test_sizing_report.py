"""The report command writes Markdown and PNG plots (without the slow optimisation)."""

from parabot_model.sizing.__main__ import main


def test_report_without_optimisation(tmp_path, capsys):
    out = tmp_path / 'sizing'
    assert main(['--out', str(out), '--no-optimise']) == 0
    text = (out / 'README.md').read_text()
    for heading in ('## 1. The thesis', '## 2. The configured design', 'Motor check'):
        assert heading in text
    pngs = sorted(p.name for p in out.glob('*.png'))
    assert {'motor_torques.png', 'static_torque_map.png', 'deflection.png'} <= set(pngs)
    for p in out.glob('*.png'):
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'sizing report written' in capsys.readouterr().err


def test_bad_arguments_answered(tmp_path, capsys):
    assert main(['--out', str(tmp_path), '--budget', '0']) == 2
    assert '--budget must be >= 1, got 0' in capsys.readouterr().err
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: [unclosed\n')
    assert main(['--out', str(tmp_path), '--config', str(bad), '--no-optimise']) == 2
    assert 'malformed YAML' in capsys.readouterr().err
