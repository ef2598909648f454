"""Rewrite the generated part of docs/parameters.md (from `## sim_bridge` to the end) from the
declarations: `.venv/bin/python scripts/regen_docs_parameters.py`."""

from pathlib import Path

from robot_control.docs import all_parameter_tables

page = Path(__file__).resolve().parent.parent / 'docs' / 'parameters.md'
text = page.read_text()
head = text[:text.index('## sim_bridge\n')]
page.write_text(head + all_parameter_tables() + '\n')
print(f'wrote {page}')
