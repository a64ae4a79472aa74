"""
The README's table of the three profiles is what profiles_figure computes now (freshness).

The table (durations, slowed_by, peak torques of one move) is regenerated and compared with
the README's text; the figure itself is drawn into a temporary folder (a PNG is written).
"""

from pathlib import Path

from parabot_model import load_robot, profiles_figure

README = Path(__file__).resolve().parents[4] / 'README.md'


def test_readme_table_is_fresh():
    table = profiles_figure.table(load_robot())
    assert table in README.read_text(), (
        'README.md (Motions the motors can follow) is stale: regenerate the table with '
        'scripts/with_env.sh python -m parabot_model.profiles_figure --out docs/profiles.png'
        f'\n{table}')


def test_figure_is_written(tmp_path):
    robot = load_robot()
    path = tmp_path / 'profiles.png'
    profiles_figure.figure(robot, profiles_figure.plans(robot), path)
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
