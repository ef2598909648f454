"""Results as data: one row per run, streamed to a Parquet dataset, safe under kill -9.

``RESULTS.parquet`` is a directory (a Parquet dataset: ``pyarrow.parquet.read_table`` and
``pandas.read_parquet`` read it whole)::

    RESULTS.parquet/
      _study.json          the study that wrote it (file, what the rows measure)
      part-000000.parquet  finished rows, a part at a time (written to a dot-name, renamed)
      _journal.jsonl       rows finished since the last part: one JSON line each, appended
                           as the run ends (readers that skip '_' and '.' names skip it)

A row is in the journal the moment its run returns, so ``kill -9`` leaves every finished row
readable: ``read_results`` (``study show``, ``--resume``) reads the parts and the journal,
drops a torn last line and keeps each run_id once; a resumed study first moves the journal
into a part. Nothing is ever overwritten without ``--force``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from robot_control.errors import ConfigError

META = '_study.json'
JOURNAL = '_journal.jsonl'
PART_ROWS = 256  # rows per part, at most
PART_SECONDS = 30.0  # a part at least this often while rows come


def _jsonable(value: Any) -> Any:
    if hasattr(value, 'tolist'):
        return value.tolist()
    return value


def _encode(row: Mapping[str, Any]) -> str:
    """One JSON line (floats as repr: read back bit for bit; NaN and inf allowed)."""
    return json.dumps({k: _jsonable(v) for k, v in row.items()}, allow_nan=True)


class ResultStore:
    """The rows of one study as they finish."""

    def __init__(self, path: str | Path, meta: Mapping[str, Any], resume: bool = False,
                 force: bool = False) -> None:
        """Create ``path`` (refused when it exists, unless ``resume`` or ``force``), or with
        ``resume`` reopen it (its rows must measure what ``meta`` measures)."""
        self.path = Path(path)
        self._pending: list[dict[str, Any]] = []
        self._schema: Any = None
        self._last_part = time.monotonic()
        exists = self.path.exists() or self.path.is_symlink()
        if exists and resume:
            self._reopen(meta)
        else:
            if exists and not force:
                raise ConfigError(f'--out {self.path}: exists; --resume to finish that study, '
                                  '--force to replace it')
            if exists:
                if self.path.is_dir() and not self.path.is_symlink():
                    shutil.rmtree(self.path)
                else:
                    self.path.unlink()
            parent = self.path.parent if str(self.path.parent) else Path('.')
            if not parent.is_dir() or not os.access(parent, os.W_OK):
                raise ConfigError(f'--out {self.path}: cannot write in {parent}')
            self.path.mkdir()
            _write_atomic(self.path / META, json.dumps(dict(meta), indent=1, default=str))
            self.parts = 0
            self.done: set[str] = set()
        self._journal = open(self.path / JOURNAL, 'a', encoding='utf-8')

    def _reopen(self, meta: Mapping[str, Any]) -> None:
        if not (self.path / META).is_file():
            raise ConfigError(f'--out {self.path}: not the results of a study (no {META}); '
                              'give another --out')
        old = json.loads((self.path / META).read_text())
        if old.get('measure') != json.loads(json.dumps(meta.get('measure'), default=str)):
            raise ConfigError(f'--resume {self.path}: those rows measure {old.get("measure")}, '
                              f'this study {meta.get("measure")}; --force to start over')
        self.parts = len(_parts(self.path))
        rows = journal_rows(self.path)
        existing = part_ids(self.path)
        self.done = set(existing)
        fresh = [r for r in rows if r['run_id'] not in self.done]
        self.done.update(r['run_id'] for r in fresh)
        if fresh:
            self._write_part(fresh)
        (self.path / JOURNAL).write_text('')  # every row of it is in a part now

    def add(self, row: Mapping[str, Any]) -> None:
        """Keep one finished row (journaled at once; a part every PART_ROWS rows)."""
        if row['run_id'] in self.done:
            return  # (a retried run that had finished after all: once only)
        self.done.add(row['run_id'])
        self._journal.write(_encode(row) + '\n')
        self._journal.flush()
        self._pending.append(dict(row))
        if len(self._pending) >= PART_ROWS or \
                time.monotonic() - self._last_part >= PART_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Move the journal's rows into a part."""
        if not self._pending:
            return
        self._write_part(self._pending)
        self._pending = []
        self._journal.seek(0)
        self._journal.truncate()
        self._last_part = time.monotonic()

    def _write_part(self, rows: list[dict[str, Any]]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq
        table = table_of(rows)
        if self._schema is not None:
            schema = pa.unify_schemas([self._schema, table.schema],
                                      promote_options='permissive')
            table = _conform(table, schema)
        self._schema = table.schema
        name = f'part-{self.parts:06d}.parquet'
        temporary = self.path / f'.{name}.tmp'
        pq.write_table(table, temporary)
        os.replace(temporary, self.path / name)
        self.parts += 1

    def close(self) -> None:
        """Write what is pending and close the journal."""
        self.flush()
        self._journal.close()


def _write_atomic(path: Path, text: str) -> None:
    temporary = path.with_name(f'.{path.name}.tmp')
    temporary.write_text(text)
    os.replace(temporary, path)


def _parts(path: Path) -> list[Path]:
    return sorted(path.glob('part-*.parquet'))


def table_of(rows: Sequence[Mapping[str, Any]]) -> Any:
    """Rows as a pyarrow Table (every column present in some row; the others null)."""
    import pyarrow as pa
    names: dict[str, None] = {}
    for row in rows:
        names.update(dict.fromkeys(row))
    columns = {}
    for name in names:
        values = [row.get(name) for row in rows]
        if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
               for v in values) and any(isinstance(v, float) for v in values):
            values = [None if v is None else float(v) for v in values]
        columns[name] = pa.array(values)
    return pa.table(columns)


def _conform(table: Any, schema: Any) -> Any:
    import pyarrow as pa
    columns = [table.column(f.name).cast(f.type) if f.name in table.column_names
               else pa.nulls(len(table), f.type) for f in schema]
    return pa.Table.from_arrays(columns, schema=schema)


def journal_rows(path: Path) -> list[dict[str, Any]]:
    """The journal's rows (a line torn by a kill is dropped)."""
    file = path / JOURNAL
    if not file.is_file():
        return []
    rows = []
    for line in file.read_text(encoding='utf-8').splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def part_ids(path: Path) -> list[str]:
    """The run_ids in the parts."""
    import pyarrow.parquet as pq
    ids: list[str] = []
    for part in _parts(path):
        ids += pq.read_table(part, columns=['run_id']).column('run_id').to_pylist()
    return ids


def read_results(path: str | Path) -> Any:
    """Every finished row (parts and journal, each run_id once), sorted by plan index."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    path = Path(path)
    if path.is_file():
        tables = [pq.read_table(path)]
    elif path.is_dir():
        tables = [pq.read_table(p) for p in _parts(path)]
        journal = journal_rows(path)
        if journal:
            tables.append(table_of(journal))
    else:
        raise ConfigError(f'{path}: no such results (robot-control study STUDY.yaml --out '
                          f'{path} writes them)')
    tables = [t for t in tables if t.num_rows]
    if not tables:
        return pa.table({'run_id': pa.array([], pa.string())})
    table = pa.concat_tables(tables, promote_options='permissive')
    ids = table.column('run_id').to_pylist()
    first: dict[str, int] = {}
    for i, run_id in enumerate(ids):
        first.setdefault(run_id, i)
    if len(first) < len(ids):
        table = table.take(sorted(first.values()))
    return table.take(pc.sort_indices(table, [('index', 'ascending')]))


def read_meta(path: str | Path) -> dict[str, Any]:
    """The ``_study.json`` of a results directory ({} for a plain file)."""
    file = Path(path) / META
    return json.loads(file.read_text()) if file.is_file() else {}


def finite(value: Any) -> bool:
    """A number that is neither null nor NaN/inf."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)
