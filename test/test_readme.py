"""The README and docs/ stay true: the parameter tables are the ones the code declares, every
scenario is described, every page the README links exists, and the README stays a front page."""

import re

from conftest import REPO

from robot_control.docs import all_parameter_tables


def test_parameter_page_matches_the_declarations():
    page = (REPO / 'docs' / 'parameters.md').read_text()
    assert all_parameter_tables() in page, (
        'regenerate: .venv/bin/python scripts/regen_docs_parameters.py')


def test_readme_names_both_commands_and_docs_name_every_scenario():
    readme = (REPO / 'README.md').read_text()
    assert 'scripts/demo' in readme and 'scripts/test' in readme
    scenarios = (REPO / 'docs' / 'scenarios.md').read_text()
    for config in sorted((REPO / 'config').glob('*.yaml')):
        assert config.name in scenarios, config.name


def test_every_local_link_of_the_readme_and_docs_exists():
    pages = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
    for page in pages:
        for target in re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', page.read_text()):
            if '://' in target:
                continue
            assert (page.parent / target).exists(), f'{page.name} links to missing {target}'


def test_readme_is_a_front_page():
    lines = (REPO / 'README.md').read_text().splitlines()
    assert len(lines) <= 200, f'README.md has {len(lines)} lines: move detail to docs/'
