"""The README stays true: its parameter tables are the ones the code declares."""

from conftest import REPO

from robot_control.docs import all_parameter_tables


def test_readme_parameter_tables_match_the_declarations():
    readme = (REPO / 'README.md').read_text()
    assert all_parameter_tables() in readme, 'run: robot-control params, paste into README.md'


def test_readme_names_both_commands_and_every_scenario():
    readme = (REPO / 'README.md').read_text()
    assert 'scripts/demo' in readme and 'scripts/test' in readme
    for config in sorted((REPO / 'config').glob('*.yaml')):
        assert config.name in readme, config.name
