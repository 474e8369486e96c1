"""A campaign's journal and table: rows that survive a crash, a Parquet file always whole.

`runs.jsonl` holds a JSON line per finished run, flushed as it finishes (a SIGKILL keeps it; a
resumed campaign reads it back); `runs.parquet` is rewritten atomically from it.
"""
import json
import math
import os
import time
from typing import Any, Iterable, Optional

from ..campaign import Campaign, CampaignError
from ..dynamics import ExitCode
from ..yamlfile import show

#: The journal's format version.
JOURNAL_FORMAT = 1
#: Seconds between two rewrites of runs.parquet while runs finish.
TABLE_INTERVAL = 1.0
#: The fixed columns of a row, before the varied keys and the assessments.
FIXED = ('index', 'seed', 'exit_code', 'message', 'wall_time')


def assessment_columns(name: str) -> tuple[str, str, str, str]:
    """The columns of one assessment: value, limit, margin, passed."""
    return f'{name}.value', f'{name}.limit', f'{name}.margin', f'{name}.passed'


class Journal:
    """runs.jsonl (append-only, one line per finished run) and runs.parquet (from it)."""

    def __init__(self, folder: str, campaign: Campaign, controller: str, resume: bool) -> None:
        self.folder = folder
        self.path = os.path.join(folder, 'runs.jsonl')
        self.table_path = os.path.join(folder, 'runs.parquet')
        self.campaign = campaign
        self.rows: dict[int, dict[str, Any]] = {}
        #: Journaled rows that were no run of this campaign (dropped, run again), the first's
        #: reason.
        self.dropped = 0
        self.first_dropped = ''
        #: Rows in runs.parquet as last written (None: not written by this campaign).
        self.table_rows: Optional[int] = None
        self.written = 0.0
        header = {'format': JOURNAL_FORMAT, 'campaign': campaign.fingerprint(),
                  'controller': controller, 'runs': campaign.runs, 'file': campaign.path}
        os.makedirs(folder, exist_ok=True)
        if os.path.exists(self.path) and os.path.getsize(self.path) > 0:
            if not resume:
                raise CampaignError(folder, 'holds the results of a campaign (runs.jsonl): '
                                    'continue it with --resume, or give another --out')
            self._read(header)
        else:
            with open(self.path, 'w', encoding='utf-8') as f:
                f.write(json.dumps(header) + '\n')
        self.file = open(self.path, 'a', encoding='utf-8')

    def _read(self, header: dict) -> None:
        with open(self.path, 'rb') as f:
            data = f.read()
        lines = data.split(b'\n')
        try:
            found = json.loads(lines[0])
        except ValueError:
            found = None
        if not isinstance(found, dict):
            raise CampaignError(self.path, 'not a campaign journal')
        for key in ('format', 'campaign', 'controller'):
            if found.get(key) != header[key]:
                raise CampaignError(self.path, 'is the journal of another campaign or '
                                    f'controller ({key} {found.get(key)!r:.60} here, '
                                    f'{header[key]!r:.60} now): give another --out')
        good = len(lines[0]) + 1
        for number, line in enumerate(lines[1:], start=2):
            try:
                row = json.loads(line)
            except ValueError:
                break  # the line a kill cut short, and anything after it
            good += len(line) + 1
            problem = self.problem(row)
            if problem is not None:  # dropped: the run is run again
                self.dropped += 1
                self.first_dropped = self.first_dropped or f'line {number}: {problem}'
                continue
            index = row['index']
            if index in self.rows and self.rows[index] != row:
                raise CampaignError(self.path, f'journals run {index} twice with different '
                                    f'results (line {number} and an earlier one): it cannot be '
                                    'trusted; give another --out')
            self.rows[index] = row
        with open(self.path, 'r+b') as f:  # drop the cut line: appends start on a clean line
            f.truncate(min(good, len(data)))

    def problem(self, row: Any) -> Optional[str]:
        """Why a journaled row is not a run of this campaign (None: it is one).

        Its fields must have their types, its index be a run of the campaign, and its seed and
        varied values be that run's.
        """
        if not isinstance(row, dict):
            return f'not a row: {show(row)}'
        index = row.get('index')
        if not isinstance(index, int) or isinstance(index, bool) \
                or not 0 <= index < self.campaign.runs:
            return f'index {show(index)} is no run of the {self.campaign.runs}'
        if not _integer(row.get('seed')) or row['seed'] != self.campaign.seed_of(index):
            return f"run {index} has seed {show(row.get("seed"))}, not the campaign's"
        if row.get('exit_code') not in tuple(ExitCode) or not _integer(row.get('exit_code')):
            return f'run {index} has exit_code {show(row.get("exit_code"))}'
        if not isinstance(row.get('message'), str) or not _number(row.get('wall_time')):
            return f'run {index} has no message or wall_time of their types'
        for path, value in self.campaign.values(index).items():
            if path not in row or row[path] != value \
                    or isinstance(row[path], bool) != isinstance(value, bool):
                return f"run {index} has {path} = {show(row.get(path))}, not the campaign's"
        for a in self.campaign.scenario.assessments:
            value, limit, margin, passed = assessment_columns(a.name)
            if not all(row.get(c) is None or _number(row.get(c)) for c in (value, limit, margin)) \
                    or row.get(passed) not in (None, True, False):
                return f'run {index} has an assessment column of the wrong type ({a.name})'
        return None

    def add(self, row: dict[str, Any]) -> None:
        """Journal one finished run (flushed: a SIGKILL after this keeps it)."""
        self.rows[int(row['index'])] = row
        self.file.write(json.dumps(row) + '\n')
        self.file.flush()
        if time.monotonic() - self.written >= TABLE_INTERVAL:
            self.write_table()

    def close(self) -> None:
        """Close the journal (fsync'd), then write the table (an OSError says it failed)."""
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
        finally:
            self.file.close()
        self.write_table()

    def write_table(self) -> None:
        """runs.parquet from the journal's rows, by index (temporary file + rename)."""
        write_table(sorted_rows(self.rows), self.campaign, self.table_path)
        self.written = time.monotonic()
        self.table_rows = len(self.rows)


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def sorted_rows(rows: dict[int, dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows in index order."""
    return [rows[i] for i in sorted(rows)]


def table_schema(campaign: Campaign, rows: Iterable[dict[str, Any]]) -> Any:
    """The Parquet schema of a campaign's table (fixed, so every run of it writes the same)."""
    import pyarrow as pa
    fields = [('index', pa.int64()), ('seed', pa.int64()), ('exit_code', pa.int64()),
              ('message', pa.string()), ('wall_time', pa.float64())]
    rows = list(rows)
    for v in campaign.variations:
        if v.random:
            fields.append((v.path, pa.float64()))
            continue
        kinds = {type(x) for x in v.values}
        fields.append((v.path, pa.bool_() if kinds == {bool} else pa.int64() if kinds == {int}
                       else pa.float64() if kinds <= {int, float} else pa.string()))
    fields += [(p, pa.float64()) for p in (campaign.fit.paths if campaign.fit else ())]
    for a in campaign.scenario.assessments:
        value, limit, margin, passed = assessment_columns(a.name)
        fields += [(value, pa.float64()), (limit, pa.float64()), (margin, pa.float64()),
                   (passed, pa.bool_())]
    return pa.schema(fields)


def write_table(rows: list[dict[str, Any]], campaign: Campaign, path: str) -> None:
    """Write `rows` as a Parquet file at `path`, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    schema = table_schema(campaign, rows)
    columns = {name: [_cell(row.get(name), schema.field(name).type) for row in rows]
               for name in schema.names}
    table = pa.table(columns, schema=schema)
    temporary = f'{path}.{os.getpid()}.tmp'
    pq.write_table(table, temporary)
    os.replace(temporary, path)


def _cell(value: Any, kind: Any) -> Any:
    import pyarrow as pa
    if kind == pa.string() and value is not None and not isinstance(value, str):
        return str(value)
    if kind == pa.float64() and value is None:
        return math.nan
    return value


