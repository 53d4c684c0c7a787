"""An accelerometer record from a CSV file, as a monitoring system or a data logger
exports it.

    time_s,wind_m_per_s,mid,quarter          # the documented layout
    0.00,12.1,0.0123,-0.0040
    ...

What real exports do, and what is done about it (each a note, or an error that says what
to do):

- the delimiter is ',', ';' or a tab: chosen from the header line (the one that splits
  it into fields holding the time column);
- comment lines ('#...') and blank lines before the header are skipped; rows with the
  wrong number of fields later on are skipped and counted;
- the time and wind columns may be named otherwise: ``time_column``/``wind_column``
  (``identify --time-column/--wind-column``); without a time column the error lists the
  header;
- time as ISO date-times (``2024-05-01 12:00:00.01``, with or without a zone) is read as
  seconds from the first;
- with ';' or tab, decimal commas ('0,123', as European exports write them) are read as
  decimal points, with a note; a BOM, CRLF line ends and quoted names are read as they are;
- empty, NaN, NA or null cells are missing values; a cell that is not a number is
  missing too, and named with examples; a column with no number at all is dropped;
- acceleration in any unit gives the same modes (the identification is linear); shapes
  are in the file's unit. A column whose name carries another quantity's unit or name
  ('SG1 [ue]', 'cable_force_kN', 'Tilt (deg)', 'T_deck [degC]': ``units.kind_of``) is not
  an acceleration: it is left out, with a note naming it.

pyarrow parses the file when it is installed (4x faster than the csv module here: 0.8 s
against 3.2 s for 30 min of 24 channels at 100 Hz, 37 MB); the same rules, cell for
cell, hold without it (``engine='python'``).
"""
from __future__ import annotations

import csv
import math
from datetime import UTC, datetime, timedelta
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from bridge_sim.io.paths import plain

from .errors import IdentificationError
from .record import Record
from .units import left_out_note, non_accelerations

TIME_COLUMN = 'time_s'
WIND_COLUMN = 'wind_m_per_s'
MAX_CSV_BYTES = 2**30  # a day of 8 channels at 100 Hz is about 0.6 GB of text
DELIMITERS = (',', ';', '\t')
ISO = object()  # a parser's mark for a column read as ISO date-times (seconds)
NULLS = ('', 'nan', 'NaN', 'NAN', 'NA', 'N/A', 'null', 'NULL', 'None', '-nan')


def read_csv(path, *, time_column: str = TIME_COLUMN, wind_column: str = WIND_COLUMN,
             engine: str = 'auto') -> Record:
    """A Record from a CSV with a time column [s or ISO date-times], an optional wind
    column [m/s] and one acceleration column per sensor (see the module's docstring).
    Rows are kept as they are (``prepare`` sorts them). Raises IdentificationError for an
    unreadable file, one without the time column, or without data."""
    from bridge_sim.io.input import InputError, read_text

    if engine not in ('auto', 'pyarrow', 'python'):
        raise IdentificationError(f"engine {engine!r}: expected 'auto', 'pyarrow' or "
                                  "'python'")
    p = Path(path)
    try:  # the one input path: a regular UTF-8 file of bounded size, no FIFO or device
        text = read_text(p, what='CSV file', max_bytes=MAX_CSV_BYTES)
    except InputError as exc:
        raise IdentificationError(f'{p}: cannot read it as CSV ({exc})') from None
    if '\r' in text and text.count('\r') != text.count('\r\n'):  # CR-only line ends
        text = text.replace('\r\n', '\n').replace('\r', '\n')
    try:
        return _read(p, text, time_column, wind_column, engine)
    except csv.Error as exc:  # e.g. a field longer than the csv module's limit
        raise IdentificationError(f'{p}: cannot read it as CSV ({exc})') from None


def _read(p: Path, text: str, time_column: str, wind_column: str, engine: str) -> Record:
    skip, header_line = _leading(text)
    if header_line is None:
        raise IdentificationError(f'{p}: empty CSV')
    delim, header = _header(p, header_line, time_column)
    names, notes = _unique(header)
    if engine == 'python':
        columns, bad, skipped, commas = _parse_python(text, skip + 1, delim, names,
                                                      time_column)
    else:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            if engine == 'pyarrow':
                raise IdentificationError('engine pyarrow: pyarrow is not installed'
                                          ) from None
            columns, bad, skipped, commas = _parse_python(text, skip + 1, delim, names,
                                                      time_column)
        else:
            columns, bad, skipped, commas = _parse_arrow(p, text, skip + 1, delim, names,
                                                  time_column)
    per = time_unit(time_column)
    if per != _NS_PER_S and bad.get(time_column) is not ISO:
        notes.append(f'column {plain(time_column)}: read in {_UNIT_WORDS[per]} (the unit '
                     'its name carries)')
    if commas:
        notes.append(f'column(s) {", ".join(map(plain, commas))}: decimal commas read as '
                     'decimal points')
    if skipped:
        notes.append(f"{skipped} row(s) with a number of fields other than the header's "
                     f'{len(names)} (comments, truncated lines): skipped')
    n = max((len(c) for c in columns), default=0)
    if n == 0:
        raise IdentificationError(f'{p}: a header and no data')
    t_raw = columns[names.index(time_column)]
    t, origin_s, t_note = _times(p, t_raw, bad.get(time_column), time_column)
    if t_note:
        notes.append(t_note)
    cols = {}
    for name, vals in zip(names, columns):
        if name == time_column:
            continue
        texts = bad.get(name, set())
        if texts is ISO:  # a second date-time column: a time, not an acceleration
            notes.append(f'column {plain(name)}: date-times, not an acceleration: dropped')
            continue
        # the cells that are not numbers at all (a number too big for a float, '9' * 400,
        # is read as infinite by both engines, and said by prepare); examples cut short
        shown = sorted(_example(x) for x in texts
                       if x.strip().lower() not in _LOWER_NULLS and math.isnan(_num(x)))
        if not np.isfinite(vals).any():
            why = f'not numeric (e.g. {", ".join(shown[:3])})' if shown else \
                'no finite value (all NaN or empty)'
            notes.append(f'column {plain(name)}: {why}: dropped')
            continue
        if shown:
            count = int(np.sum(~np.isfinite(vals)))
            notes.append(f'column {plain(name)}: {count} non-numeric or missing cell(s) (e.g. '
                         f'{", ".join(shown[:3])}) read as missing')
        cols[name] = vals
    wind = cols.pop(wind_column, None)
    other = non_accelerations(cols)  # strain, force, tilt...: not accelerations
    if other:
        notes.append(left_out_note(other))
        cols = {k: v for k, v in cols.items() if k not in other}
    if not cols:
        raise IdentificationError(f'{p}: no acceleration column besides {time_column!r}'
                                  + (f' and {wind_column!r}' if wind is not None else '')
                                  + (f' ({left_out_note(other)})' if other else ''))
    acc = np.column_stack(list(cols.values()))
    return Record(t, acc, tuple(cols), None if wind is None else t.copy(), wind,
                  notes=tuple(notes), origin_s=origin_s)


_LOWER_NULLS = {x.lower() for x in NULLS} | {'inf', '-inf', '+inf'}


def _example(cell: str, limit: int = 40) -> str:
    """A cell shown in a note: repr, its middle cut past ``limit`` characters (a 50 MB
    cell is not echoed)."""
    c = cell.strip()
    return repr(c if len(c) <= limit else f'{c[:limit // 2]}...{c[-limit // 2:]}')


def _leading(text: str):
    """(lines before the header, the header line): blank and '#' lines are skipped."""
    pos, skip = 0, 0
    while pos <= len(text):
        end = text.find('\n', pos)
        line = text[pos:] if end < 0 else text[pos:end]
        if line.strip() and not line.lstrip().startswith('#'):
            return skip, line.rstrip('\r')
        if end < 0:
            return skip, None
        skip += 1
        pos = end + 1
    return skip, None


def _header(p: Path, line: str, time_column: str):
    """(delimiter, field names) of the header line: the delimiter whose fields hold the
    time column (the most fields if several do)."""
    best = None
    for d in DELIMITERS:
        fields = [f.strip().strip('"').strip() for f in next(csv.reader([line],
                                                                        delimiter=d))]
        if time_column in fields and (best is None or len(fields) > len(best[1])):
            best = (d, fields)
    if best is None:
        raise IdentificationError(
            f'{p}: no {time_column!r} column (header: {plain(line, 200)}); name the time column '
            'with --time-column NAME (and the anemometer with --wind-column NAME); '
            "delimiters tried: ',', ';', tab")
    return best


def _unique(header):
    """Field names made unique ('a', 'a' -> 'a', 'a.2'), with a note for each rename."""
    seen, out, notes = {}, [], []
    for h in header:
        name = h or 'unnamed'
        if name in seen:
            seen[name] += 1
            new = f'{name}.{seen[name]}'
            notes.append(f'column {name!r} appears {seen[name]} times: this one is {new!r}')
            name = new
        else:
            seen[name] = 1
        out.append(name)
    return out, notes


def _numbers(cells, delim: str):
    """(the cells as floats, NaN where not a number; whether a decimal comma was read).
    With ';' or tab as the delimiter, a cell that is a number only with a decimal comma
    ('0,123', as European exports write them) is read with the comma as the decimal
    point, in a column of commas or among cells with points."""
    vals = np.array([_num(c) for c in cells], float)
    if delim == ',':
        return vals, False
    # a cell that is a number only with its comma as the point is read so, also among
    # cells with points (exports that mix them row by row, issue 31.6): never dropped
    # silently as missing; '1,234.5' (a thousands comma) stays not a number, and is named
    miss = np.flatnonzero(~np.isfinite(vals))
    comma = [(i, _num(cells[i].replace(',', '.'))) for i in miss if ',' in cells[i]]
    comma = [(i, v) for i, v in comma if math.isfinite(v)]
    if not comma:
        return vals, False
    for i, v in comma:
        vals[i] = v
    return vals, True


def _unquoted(text: str) -> str:
    """A cell without the quotes around it ('"0.123"': some exporters quote every cell).
    Quotes are CSV syntax within a line (a quoted cell may hold the delimiter), never
    across lines: one stray '"' opened a field that ran to the next quote, and 2299 rows
    of 2400 were read as '1 row(s) with a number of fields other than the header's'."""
    t = text.strip()
    return t[1:-1].strip() if len(t) >= 2 and t[0] == t[-1] == '"' else t


def _num(text: str) -> float:
    """A cell as a float, NaN where it is not a number. Python's float() also takes
    digit groups written with '_' ('0.0_0123' is 0.00123) and digits of other scripts
    ('\u0661\u0662'): no logger writes those, and pyarrow reads neither, so they are not
    numbers here (issue 31.6: a cell is read right or named, never read as another)."""
    if '_' in text or not text.isascii():
        return math.nan
    try:
        return float(_unquoted(text))
    except ValueError:
        return math.nan


def _parse_python(text, first_row: int, delim: str, names, time_column: str):
    """(columns as float arrays, {name: non-numeric texts}, rows skipped) with the csv
    module; non-numeric cells are NaN, their texts kept per column; a time column of
    ISO date-times is read as seconds since the epoch (texts ``ISO``)."""
    width = len(names)
    lines = text.splitlines()[first_row:]
    rows, skipped = [], 0
    for line in lines:  # each line on its own: a quote never opens a field past its end
        r = next(csv.reader((line,), delimiter=delim), [])
        if not r or (len(r) == 1 and not r[0].strip()):
            continue
        if len(r) != width:
            skipped += 1
            continue
        rows.append(r)
    cols, bad, commas = [], {}, []
    for j, name in enumerate(names):
        cells = [r[j] for r in rows]
        if name == time_column:
            vals, bad[name], comma = _stamps_ns(cells, delim, time_unit(time_column))
            cols.append(vals)
            commas += [name] if comma else []
            continue
        vals, comma = _numbers(cells, delim)
        if comma:
            commas.append(name)
        miss = ~np.isfinite(vals)
        if miss.any():
            bad[name] = {cells[i].strip() for i in np.flatnonzero(miss)[:10000]}
        cols.append(vals)
    return cols, bad, skipped, commas


MISSING_NS = np.iinfo(np.int64).min  # a stamp that is not a time
MAX_STAMP_S = 4e9  # |stamp| [s] at most: epoch seconds to 2096; differences fit int64 ns
_NS_PER_S = 10**9
#: a time column's unit, from its name ('time_ms', 'Time [us]', 't (min)'): ns per unit
TIME_UNITS = {**dict.fromkeys(('s', 'sec', 'secs', 'second', 'seconds'), 10**9),
              **dict.fromkeys(('ms', 'msec', 'msecs', 'millisecond', 'milliseconds'), 10**6),
              **dict.fromkeys(('us', 'usec', 'usecs', 'microsecond', 'microseconds'), 10**3),
              **dict.fromkeys(('ns', 'nsec', 'nsecs', 'nanosecond', 'nanoseconds'), 1),
              **dict.fromkeys(('min', 'mins', 'minute', 'minutes'), 60 * 10**9),
              **dict.fromkeys(('h', 'hr', 'hrs', 'hour', 'hours'), 3600 * 10**9)}
_UNIT_WORDS = {10**6: 'milliseconds', 10**3: 'microseconds', 1: 'nanoseconds',
               60 * 10**9: 'minutes', 3600 * 10**9: 'hours'}


def time_unit(name: str) -> int:
    """ns per unit of a time column, by the unit its name carries: 'name [unit]',
    'name (unit)', 'name in unit', or a last word after '_', '-', '.' or a space
    ('time_ms', 'Timestamp us'); seconds when it carries none. A logger's 'time_ms' read
    as seconds gave 1000x too low a rate, and 'time_us' a window plan of 133 334 windows."""
    import re

    n = str(name).strip()
    m = re.match(r'^.*?\s*[\[\(\{<]\s*([^\]\)\}>]*?)\s*[\]\)\}>]\s*$', n) or \
        re.match(r'^.*\S\s+in\s+(\S+)$', n, re.IGNORECASE)
    word = m.group(1) if m else re.split(r'[_\s.\-]+', n)[-1] if re.search(
        r'[_\s.\-]', n) else ''
    word = word.strip().lower().replace('µ', 'u').replace('μ', 'u')
    return TIME_UNITS.get(word, _NS_PER_S)


def _stamps_ns(cells, delim: str, ns_per_unit: int = 10**9):
    """The time column exactly: (int64 nanoseconds, MISSING_NS where a cell is not a
    time; ``ISO`` or the set of the texts that are not times; whether a decimal comma
    was read). Numbers are read as exact
    decimals (``Decimal``), never through a float, so '1735000000.05' and '-999.95' keep
    every digit; ISO 8601 date-times (if the first cell is one) to the microsecond. A
    decimal comma is read as the point where the delimiter is not a comma. ``ns_per_unit``:
    the column's unit [ns] (10^9: seconds; ``time_unit`` reads it from the name)."""
    out = np.full(len(cells), MISSING_NS, np.int64)
    comma = False
    bound = Decimal(int(MAX_STAMP_S) * 10**9)  # |stamp| [ns] at most
    for i, c in enumerate(cells):
        c = _unquoted(c)
        if delim != ',' and ',' in c:
            c, comma = c.replace(',', '.'), True
        if '_' in c or not c.isascii():  # Decimal() takes '1_0.5' and other scripts' digits
            continue
        whole, _, frac = c.partition('.')
        if ns_per_unit == _NS_PER_S and 0 < len(frac) <= 9 and frac.isdigit() and \
                whole.lstrip('-').isdigit() and len(whole) < 11:
            # the usual '1798000000.05' s: integers only, no Decimal
            ns = int(whole) * 10**9 + int(frac) * 10**(9 - len(frac)) * (
                -1 if whole.startswith('-') else 1)
            if abs(ns) <= MAX_STAMP_S * 1e9:
                out[i] = ns
            continue
        try:
            d = Decimal(c)
        except InvalidOperation:
            continue
        # the exponent first: abs() of '1e999999999' overflows the decimal context
        if not d.is_finite() or (not d.is_zero() and d.adjusted() > 30):
            continue
        ns = d * ns_per_unit
        if ns.copy_abs() <= bound:
            out[i] = int(ns.to_integral_value(ROUND_HALF_EVEN))
    ok = out != MISSING_NS
    if not ok.any() and cells:
        iso = _iso_ns(cells)
        if iso is not None:
            return iso, ISO, False
    return out, {cells[i].strip() for i in np.flatnonzero(~ok)[:10000]}, comma


def _iso_ns(cells):
    """Nanoseconds since the epoch of ISO 8601 date-times (naive ones taken as UTC),
    exact to the microsecond (integer arithmetic on the datetime), or None when the
    first cell is not one; a later cell that is not one is MISSING_NS."""
    epoch = datetime(1970, 1, 1, tzinfo=UTC)
    us = timedelta(microseconds=1)

    def one(c):
        d = datetime.fromisoformat(_unquoted(c).replace('Z', '+00:00'))
        return ((d if d.tzinfo else d.replace(tzinfo=UTC)) - epoch) // us * 1000
    try:
        one(cells[0])
    except ValueError:
        return None
    out = np.empty(len(cells), np.int64)
    for i, c in enumerate(cells):
        try:
            out[i] = one(c)
        except (ValueError, OverflowError):
            out[i] = MISSING_NS
    return out


def _holds_line_end(col) -> bool:
    """Whether a text column of a pyarrow table has a cell with a line end in it."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if not (pa.types.is_string(col.type) or pa.types.is_large_string(col.type)):
        return False
    return bool(pc.any(pc.match_substring_regex(col, '[\r\n]')).as_py())


def _parse_arrow(p: Path, text: str, first_row: int, delim: str, names,
                 time_column: str):
    """As ``_parse_python``, by pyarrow; a column pyarrow cannot type as numbers (some
    cell is text) is converted cell by cell as the csv module would."""
    import pyarrow as pa
    from pyarrow import csv as pacsv

    skipped = [0]
    spanned = []  # a quoted field that ran past its line's end (a stray quote)

    def on_invalid(row):
        skipped[0] += 1
        if '\n' in (row.text or '') or '\r' in (row.text or ''):
            spanned.append(row.number)
        return 'skip'

    try:
        table = pacsv.read_csv(
            pa.py_buffer(text.encode('utf-8')),
            read_options=pacsv.ReadOptions(skip_rows=first_row, column_names=list(names),
                                           block_size=1 << 24),
            parse_options=pacsv.ParseOptions(delimiter=delim, invalid_row_handler=on_invalid,
                                             ignore_empty_lines=True),
            convert_options=pacsv.ConvertOptions(null_values=list(NULLS),
                                                 strings_can_be_null=True,
                                                 column_types={time_column: pa.string()}))
    except (pa.ArrowInvalid, pa.ArrowException) as exc:
        raise IdentificationError(f'{p}: cannot read it as CSV ({exc})') from None
    if spanned or any(_holds_line_end(table.column(j)) for j in range(table.num_columns)):
        # pyarrow lets a quote open a field across lines (a skipped row, or rows merged
        # into one cell); the csv module, line by line, keeps the quote to its own row
        return _parse_python(text, first_row, delim, names, time_column)
    cols, bad, commas = [], {}, []
    for j, name in enumerate(names):
        col = table.column(j)
        typ = col.type
        if name == time_column:  # as text, read exactly (``_stamps_ns``)
            cells = ['' if c is None else c for c in col.to_pylist()]
            vals, bad[name], comma = _stamps_ns(cells, delim, time_unit(time_column))
            commas += [name] if comma else []
        elif pa.types.is_timestamp(typ):  # ISO date-times: seconds since the epoch (UTC)
            ns = col.cast(pa.timestamp('ns', tz=typ.tz)).cast(pa.int64())
            vals = ns.to_numpy(zero_copy_only=False).astype(float) / 1e9
            vals[np.asarray(col.is_null())] = math.nan
            bad[name] = ISO
        elif pa.types.is_integer(typ) or pa.types.is_floating(typ) or pa.types.is_null(typ) \
                or pa.types.is_boolean(typ):
            vals = np.asarray(col.cast(pa.float64()).fill_null(math.nan)
                              .to_numpy(zero_copy_only=False), float)
        else:  # text somewhere: cell by cell, as the csv module would
            cells = ['' if c is None else str(c) for c in col.to_pylist()]
            vals, comma = _numbers(cells, delim)
            if comma:
                commas.append(name)
            miss = ~np.isfinite(vals)
            if miss.any():
                bad[name] = {cells[i].strip() for i in np.flatnonzero(miss)[:10000]}
        cols.append(vals)
    return cols, bad, skipped[0], commas


def _times(p: Path, ns: np.ndarray, texts, name: str):
    """(times [s] from the first stamp, the first stamp [s], note or None) from exact
    nanoseconds: the start is subtracted in integers before any float, so the same
    samples give the same times whatever the origin (seconds from 0, shifted, epoch
    seconds, ISO date-times). A stamp that is not a time is NaN."""
    ok = ns != MISSING_NS
    if not ok.any():
        shown = sorted(texts or ())[:3]
        raise IdentificationError(f'{p}: column {name!r} holds no number and no ISO '
                                  f'date-time (e.g. {", ".join(map(repr, shown))}): give the '
                                  'time in seconds, or as ISO 8601 date-times')
    ns0 = int(ns[ok].min())
    t = np.where(ok, (ns - ns0) / 1e9, math.nan)  # the difference is exact in int64
    origin_s = ns0 / 1e9
    if texts is ISO:
        when = datetime.fromtimestamp(ns0 // 10**9, tz=UTC).replace(
            microsecond=(ns0 % 10**9) // 1000).isoformat()
        return t, 0.0, (f'column {plain(name)}: ISO date-times, read as seconds from the '
                        f'first ({when})')
    return t, origin_s, None
