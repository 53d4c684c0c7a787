"""The file-content tier's grammar (tests/test_file_grammar.py, issue 31.10): small
production rules for each format bridge-sim reads, each applied to one good file.

A rule takes the good document (a CSV as header + rows, a bag directory, a bridge YAML
text) and returns the hostile bytes; its expectation says what a reader must make of it:

- ``same``: read right, the same result as the good file (the same printed modes);
- ``note:WORDS``: a result with the truth's modes and a note (stderr) holding every word
  of WORDS, naming what was dropped or changed;
- ``refuse:WORDS``: one error line (exit 2) holding every word of WORDS;
- ``either:WORDS``: a one-line refusal or a note, each holding WORDS (the rule is
  ambiguous by nature: e.g. 1e308 in an acceleration column may be read and dropped, or
  the file refused).

Nothing is stored: every file is made at run time from seeded synthetic data
(``bridge_sim.identification.synthetic``: two modes of known frequency).
"""
from __future__ import annotations

import random
import shutil
import struct
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

SEED = 31
FS = 10.0  # Hz
DURATION_S = 240.0
TRUTH_HZ = (0.5, 1.3)  # the synthetic record's modes
SHAPES = ((1.0, 0.5), (0.7, -0.8))  # mode r at the sensors (mid, quarter)
SENSORS = ('mid', 'quarter')
WIND = 20.0
EPOCH_S = 1_700_000_000  # a logger's epoch seconds


def synthetic_accelerations():
    """(n, 2) accelerations [m/s^2] of the two modes (2 % damping), seeded."""
    import numpy as np

    from bridge_sim.identification.synthetic import modal_record

    y = modal_record(TRUTH_HZ, (0.02, 0.02), np.array(SHAPES).T, FS, DURATION_S, seed=SEED)
    return y


# --- CSV --------------------------------------------------------------------------------
@dataclass
class Csv:
    """A logger's CSV: ``header`` names, ``rows`` of cells (text), and how it is written."""

    header: list[str]
    rows: list[list[str]]
    delim: str = ','
    line_end: str = '\n'
    bom: bool = False
    preamble: list[str] = field(default_factory=list)

    def render(self) -> bytes:
        lines = self.preamble + [self.delim.join(self.header)] + [
            self.delim.join(r) for r in self.rows]
        text = self.line_end.join(lines) + self.line_end
        return ('\ufeff' if self.bom else '').encode() + text.encode('utf-8', 'surrogatepass')

    def copy(self) -> Csv:
        return Csv(list(self.header), [list(r) for r in self.rows], self.delim,
                   self.line_end, self.bom, list(self.preamble))


def good_csv(y) -> Csv:
    n = len(y)
    rows = [[f'{i / FS:.1f}', f'{WIND:.1f}', f'{y[i, 0]:.6g}', f'{y[i, 1]:.6g}']
            for i in range(n)]
    return Csv(['time_s', 'wind_m_per_s', *SENSORS], rows)


def _time(c: Csv, fmt) -> Csv:
    c = c.copy()
    for i, r in enumerate(c.rows):
        r[0] = fmt(i)
    return c


def _iso(i: int, z: str = '') -> str:
    t = datetime(2024, 5, 1, 12, 0, 0, tzinfo=UTC) + timedelta(microseconds=i * 100_000)
    return t.strftime('%Y-%m-%dT%H:%M:%S.%f') + z


def _iso_dst(i: int) -> str:
    """Local time at UTC+1, then at UTC+2 from 240 samples on (a DST switch): the same
    instants as ``_iso(i, 'Z')``."""
    t = datetime(2024, 5, 1, 12, 0, 0, tzinfo=UTC) + timedelta(microseconds=i * 100_000)
    h = 1 if i < 240 else 2
    return (t + timedelta(hours=h)).strftime('%Y-%m-%dT%H:%M:%S.%f') + f'+0{h}:00'


def _iso_leap(i: int) -> str:
    """UTC stamps across midnight, one second written as the leap second 23:59:60."""
    t = datetime(2016, 12, 31, 23, 59, 0, tzinfo=UTC) + timedelta(microseconds=i * 100_000)
    text = t.strftime('%Y-%m-%dT%H:%M:%S.%f') + 'Z'
    return text.replace('2017-01-01T00:00:00.0', '2016-12-31T23:59:60.0') if i == 600 else text


def _quoted(c: Csv) -> Csv:
    c = c.copy()
    c.rows = [[f'"{x}"' for x in r] for r in c.rows]
    return c


def _cells(c: Csv, col: int, rows, value: str) -> Csv:
    c = c.copy()
    for i in rows:
        c.rows[i][col] = value
    return c


def _rename(c: Csv, col: int, name: str) -> Csv:
    c = c.copy()
    c.header[col] = name
    return c


def _delim(c: Csv, d: str, comma_rows=()) -> Csv:
    c = c.copy()
    c.delim = d
    for i in comma_rows:
        c.rows[i] = [x.replace('.', ',') for x in c.rows[i]]
    return c


def _with(c: Csv, **kw) -> Csv:
    c = c.copy()
    for k, v in kw.items():
        setattr(c, k, v)
    return c


def _repeat_pairs(c: Csv) -> Csv:
    c = c.copy()
    for i in range(1, len(c.rows), 2):
        c.rows[i][0] = c.rows[i - 1][0]
    return c


def _shuffled(c: Csv) -> Csv:
    c = c.copy()
    random.Random(SEED).shuffle(c.rows)
    return c


def _gap(c: Csv, a: int, b: int) -> Csv:
    c = c.copy()
    del c.rows[a:b]
    return c


def _far_row(c: Csv, t: str) -> Csv:
    c = c.copy()
    c.rows.append([t] + c.rows[-1][1:])
    return c


def _wide(c: Csv, k: int, rows: int) -> Csv:
    c = c.copy()
    c.header = c.header + [f'ch{j}' for j in range(k)]
    c.rows = [r + ['0.001'] * k for r in c.rows[:rows]]
    return c


def _add_column(c: Csv, name: str, value: str) -> Csv:
    c = c.copy()
    c.header.append(name)
    for r in c.rows:
        r.append(value)
    return c


def _short_rows(c: Csv, rows) -> Csv:
    c = c.copy()
    for i in rows:
        c.rows[i] = c.rows[i][:2]
    return c


FEW = range(100, 104)  # a few rows (of 2400)
#: the CSV grammar: rule -> (make(good Csv) -> Csv, expectation). Header, cells, time
#: column, line ends and BOM; each rule is read by identify and spectrum.
CSV_RULES = {
    # header
    'header_units_in_names': (lambda c: _rename(_rename(c, 2, 'mid [m/s^2]'), 3,
                                                'quarter (g)'), 'same'),
    'header_other_quantity': (lambda c: _add_column(c, 'SG1 [ue]', '12.5'),
                              'note:SG1'),
    'header_duplicate_names': (lambda c: _rename(c, 3, 'mid'), 'note:mid'),
    'header_control_characters': (lambda c: _rename(c, 3, 'qu\x1b[31m\narter\x07'), 'same'),
    'header_bidi_override': (lambda c: _rename(c, 3, '\u202equarter'), 'same'),
    'header_empty_name': (lambda c: _rename(c, 3, ''), 'either:'),
    'header_quoted_with_delimiter': (lambda c: _rename(c, 3, '"quarter,span"'), 'same'),
    'header_no_time_column': (lambda c: _rename(c, 0, 'stamp'), 'refuse:time_s'),
    'header_huge_name': (lambda c: _rename(c, 3, 'q' * 200_000), 'either:'),
    'header_12000_channels': (lambda c: _wide(c, 12_000, 20), 'refuse:'),
    'header_preamble_comments': (lambda c: _with(c, preamble=['# logger 7', '', '# x']),
                                 'same'),
    # cells
    'cell_decimal_comma_mixed': (lambda c: _delim(c, ';', comma_rows=range(0, 2400, 3)),
                                 'same'),
    'cell_decimal_comma_all': (lambda c: _delim(c, ';', comma_rows=range(2400)), 'same'),
    'cell_thousands_comma': (lambda c: _cells(_delim(c, ';'), 2, FEW, '1,234.5'),
                             'note:mid'),
    'cell_nan_few': (lambda c: _cells(c, 2, FEW, 'NaN'), 'note:mid'),
    'cell_empty_few': (lambda c: _cells(c, 2, FEW, ''), 'note:mid'),
    'cell_text_few': (lambda c: _cells(c, 2, FEW, 'ERR'), 'note:mid'),
    'cell_inf_few': (lambda c: _cells(c, 2, FEW, 'inf'), 'either:mid'),
    'cell_one_1e308': (lambda c: _cells(c, 2, [500], '1e308'), 'either:mid'),
    'cell_one_huge_integer': (lambda c: _cells(c, 2, [500], '9' * 400), 'either:mid'),
    'cell_subnormal': (lambda c: _cells(c, 2, [500], '5e-324'), 'same_modes'),
    # (one channel left: identify may find the record too short for it, and say so)
    'cell_all_nan_channel': (lambda c: _cells(c, 3, range(2400), 'nan'), 'either:quarter'),
    'cell_constant_channel': (lambda c: _cells(c, 3, range(2400), '0.5'),
                              'either:quarter'),
    'cell_short_rows': (lambda c: _short_rows(c, FEW), 'note:4'),
    'cell_nul_byte': (lambda c: _cells(c, 2, [7], '0.1\x00'), 'refuse:'),
    'cell_50mb': (lambda c: _cells(c, 2, [9], '1' * 50_000_000), 'either:'),
    'wind_nan_everywhere': (lambda c: _cells(c, 1, range(2400), 'nan'), 'either:'),
    # winds that are no wind (identification.record.MAX_WIND_M_PER_S): a column in other
    # units, and a few 1e300 spikes (one made its window's mean wind 1e297 m/s)
    'wind_above_200_everywhere': (lambda c: _cells(c, 1, range(2400), '500'), 'either:'),
    'wind_spikes_1e300': (lambda c: _cells(c, 1, FEW, '1e300'), 'either:'),
    # time column
    'time_epoch_seconds': (lambda c: _time(c, lambda i: f'{EPOCH_S + i / FS:.1f}'), 'same'),
    'time_iso8601': (lambda c: _time(c, _iso), 'same'),
    'time_iso8601_zulu': (lambda c: _time(c, lambda i: _iso(i, 'Z')), 'same'),
    'time_iso8601_offset': (lambda c: _time(c, lambda i: _iso(i, '+02:00')), 'same'),
    'time_shifted_negative': (lambda c: _time(c, lambda i: f'{i / FS - 1000:.1f}'), 'same'),
    'time_exponent_notation': (lambda c: _time(c, lambda i: f'{i * 1000:d}e-4'), 'same'),
    'time_repeated_pairs': (_repeat_pairs, 'refuse:repeat'),
    'time_one_repeated': (lambda c: _cells(c, 0, [201], c.rows[200][0]), 'note:'),
    'time_unsorted': (_shuffled, 'same'),
    'time_gap_20s': (lambda c: _gap(c, 1000, 1200), 'note:gap'),
    'time_mostly_gap': (lambda c: _far_row(c, '1000000'), 'refuse:gap'),
    'time_beyond_epoch_range': (lambda c: _far_row(c, '1e308'), 'either:'),
    'time_not_a_number': (lambda c: _cells(c, 0, [300], 'noon'), 'note:'),
    'time_uneven': (lambda c: _time(c, lambda i: f'{i / FS + (0.03 if i % 2 else 0):.2f}'),
                    'refuse:'),
    # hardening round 4: an exponent past the decimal context (a decimal.Overflow
    # traceback), digit groups and other scripts' digits (float() and Decimal() took
    # '1_0.5' as 10.5), stamps 1e6 s apart (a plan of 1.3 million one-sample windows:
    # a hang), an ISO offset that changes mid-record (a DST switch: read right), a leap
    # second (23:59:60: the row is not a time, dropped with a note)
    'time_exponent_overflow': (lambda c: _cells(c, 0, [700], '1e999999999'), 'note:'),
    'time_digit_groups': (lambda c: _cells(c, 0, range(300, 2400, 7),
                                           '1_0.5'), 'note:'),
    'time_other_script_digits': (lambda c: _cells(c, 0, [700], '\u0667\u0660.\u0660'), 'note:'),
    'time_stamps_1e6_s_apart': (lambda c: _time(c, lambda i: f'{i * 1_000_000}'), 'refuse:'),
    'time_iso8601_dst_switch': (lambda c: _time(c, _iso_dst), 'same'),
    'time_iso8601_leap_second': (lambda c: _time(c, _iso_leap), 'note:'),
    'cell_digit_groups': (lambda c: _cells(c, 2, FEW, '0.0_01'), 'note:mid'),
    # one stray quote opened a field that ran to the end of the file: 2299 rows lost as
    # '1 row(s) ... skipped'; quotes are CSV syntax within a line only, so the stray one
    # takes its own row (the rest of its line is one field: a row of the wrong width)
    'cell_stray_quote': (lambda c: _cells(c, 2, [101], '"' + c.rows[101][2]),
                         'note:1 row(s)'),
    # two stray quotes 100 rows apart: pyarrow joined the rows between into one cell
    'cell_two_stray_quotes': (lambda c: _cells(_cells(c, 2, [101], '"' + c.rows[101][2]),
                                               2, [201], '"' + c.rows[201][2]),
                              'note:2 row(s)'),
    'cell_every_cell_quoted': (lambda c: _quoted(c), 'same'),
    'cell_other_script_digits': (lambda c: _cells(c, 2, FEW, '\u0660.\u0660\u0661'),
                                 'note:mid'),
    # line ends, encoding
    'line_end_crlf': (lambda c: _with(c, line_end='\r\n'), 'same'),
    'line_end_cr_only': (lambda c: _with(c, line_end='\r'), 'either:'),
    'bom_utf8': (lambda c: _with(c, bom=True), 'same'),
    'bom_with_crlf_and_semicolon': (lambda c: _with(_delim(c, ';'), bom=True,
                                                    line_end='\r\n'), 'same'),
    'encoding_latin1_cell': (None, 'refuse:'),  # made in make_csv (not UTF-8)
    # a spreadsheet's 'Unicode text' export: UTF-16 with its BOM (read), and without it
    # (it was 'a binary file (it holds NUL bytes)': now named as UTF-16)
    'encoding_utf16_bom': (None, 'same'),
    'encoding_utf16_no_bom': (None, 'refuse:UTF-16'),
}


def make_csv(rule: str, good: Csv) -> bytes:
    if rule == 'encoding_latin1_cell':
        return good.render().replace(b'time_s', b'time_s', 1) + b'# caf\xe9\n'
    if rule == 'encoding_utf16_bom':
        return good.render().decode().encode('utf-16')
    if rule == 'encoding_utf16_no_bom':
        return good.render().decode().encode('utf-16-le')
    return CSV_RULES[rule][0](good).render()


# --- wind CSV (wind csv FILE): time [s], speed [m/s] -------------------------------------
WIND_GOOD = [(i * 10.0, 20.0 + (i % 5)) for i in range(30)]


def _wind(rows, line_end='\n', bom=False, header='time,speed') -> bytes:
    text = line_end.join(([header] if header else []) + [f'{a},{b}' for a, b in rows])
    return ('\ufeff' if bom else '').encode() + (text + line_end).encode()


WIND_RULES = {
    'line_end_crlf': (_wind(WIND_GOOD, '\r\n'), 'same'),
    'line_end_cr_only': (_wind(WIND_GOOD, '\r'), 'either:'),
    'bom_utf8': (_wind(WIND_GOOD, bom=True), 'same'),
    'header_with_units': (_wind(WIND_GOOD, header='time [s],speed [m/s]'), 'same'),
    'header_control_characters': (_wind(WIND_GOOD, header='t\x1b[2J,speed\x07'), 'same'),
    'time_epoch_seconds': (_wind([(EPOCH_S + a, b) for a, b in WIND_GOOD]), 'either:'),
    'time_unsorted': (_wind(WIND_GOOD[5:] + WIND_GOOD[:5]), 'refuse:'),
    'time_repeated': (_wind(WIND_GOOD[:3] + WIND_GOOD[2:]), 'refuse:'),
    'time_huge_integer': (_wind(WIND_GOOD[:-1] + [(int('9' * 400), 20.0)]), 'refuse:'),
    'speed_huge_integer': (_wind(WIND_GOOD[:-1] + [(300.0, int('9' * 400))]), 'refuse:'),
    'speed_subnormal': (_wind(WIND_GOOD[:-1] + [(300.0, 5e-324)]), 'either:'),
    'speed_empty': (_wind(WIND_GOOD).replace(b'\n100.0,20.0\n', b'\n100.0,\n'), 'refuse:'),
    'decimal_comma': (_wind(WIND_GOOD).replace(b'.0', b',0'), 'refuse:'),
    'header_12000_columns': (b','.join([b'c'] * 12000) + b'\n' + _wind(WIND_GOOD, header=''),
                             'refuse:'),
}


# --- bags --------------------------------------------------------------------------------
def write_imu_bag(path: Path, y, *, compression: str = 'zstd', deck_frames: int = 20) -> Path:
    """A bag as the node writes it: the two sensors' Imu readings at FS, wind/speed at
    1 Hz, the bridge/description, and a few deck frames (replay, view)."""
    import numpy as np
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, String

    from bridge_sim.physics.model.params import BridgeParams
    from bridge_sim.ros.sensors import IMU_TYPE, imu_msg, imu_topic
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter
    from support.sensors import description_text

    with BagWriter(path, log_time='sim', compression=compression) as bag:
        bag.write('/bridge/description', 'std_msgs/msg/String',
                  serialize_message(String(data=description_text(BridgeParams.case_study()))),
                  0, 0)
        for i in range(len(y)):
            ns = int(i * 1e9 / FS)
            if i % int(FS) == 0:
                bag.write('/wind/speed', 'std_msgs/msg/Float64',
                          serialize_message(Float64(data=WIND)), ns, ns)
            if i < deck_frames:
                z = np.sin(np.linspace(0, np.pi, 17)) * 0.01 * i
                bag.write('/deck/displacement', 'std_msgs/msg/Float64MultiArray',
                          serialize_message(rm.displacement_msg(z)), ns, ns)
            for k, name in enumerate(SENSORS):
                msg = imu_msg(ns, f'sensor_{name}', float(y[i, k]), 1e-6,
                              include_gravity=True)
                bag.write('/' + imu_topic(name), IMU_TYPE, serialize_message(msg), ns, ns)
    return path


def copy_bag(good: Path, dest: Path) -> Path:
    shutil.copytree(good, dest)
    return dest


def mcap_file(bag: Path) -> Path:
    return next(bag.glob('*.mcap'))


# metadata.yaml rules: the good metadata's text -> hostile text
def _meta_replace(old: str, new: str):
    def f(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)
    return f


def _meta_custom(value: str):
    def f(text: str) -> str:
        head, sep, _ = text.partition('  custom_data:')
        assert sep, 'custom_data'
        return head + '  custom_data: ' + value + '\n'
    return f


def _deep(n: int) -> str:
    return '[' * n + ']' * n


META_RULES = {
    'version_string': (_meta_replace('  version: ', '  version: "nine" #'), 'any'),
    'storage_unknown': (_meta_replace('storage_identifier: mcap', 'storage_identifier: '
                                      'sqlite3'), 'refuse:'),
    'storage_number': (_meta_replace('storage_identifier: mcap', 'storage_identifier: 7'),
                       'any'),
    'files_not_a_list': (_meta_replace('  relative_file_paths:', '  relative_file_paths: 5'
                                       '\n  unused_paths:'), 'any'),
    'file_path_escapes': (_meta_replace('  relative_file_paths:\n  - ',
                                        '  relative_file_paths:\n  - ../../../etc/passwd\n'
                                        '  - '), 'any'),
    'file_path_absolute': (_meta_replace('  relative_file_paths:\n  - ',
                                         '  relative_file_paths:\n  - /etc/passwd\n  - '),
                           'any'),
    'message_count_400_digits': (_meta_replace('  message_count: ', '  message_count: '
                                               + '9' * 400 + ' #'), 'any'),
    'message_count_negative': (_meta_replace('  message_count: ', '  message_count: -5 #'),
                               'any'),
    'duration_huge_float': (_meta_replace('nanoseconds: ', 'nanoseconds: 1e308 #'), 'any'),
    'depth_40': (_meta_custom('{a: ' + _deep(40) + '}'), 'any'),
    'huge_list_30k': (_meta_custom('{}\n  extra: [' + ', '.join(['1'] * 30_000) + ']'),
                      'any'),
    'custom_data_list': (_meta_custom('[a, b]'), 'any'),
    'custom_data_string': (_meta_custom('hello'), 'any'),
    'custom_data_value_mapping': (_meta_custom('{k: {deep: 1}}'), 'any'),
    'custom_data_deep_json_description': (
        _meta_custom("{bridge_sim.bridge: '" + '[' * 50_000 + ']' * 50_000 + "'}"), 'any'),
    'duplicate_key': (lambda t: t + '  version: 3\n', 'any'),
    'not_a_mapping': (lambda t: '- 1\n- 2\n', 'any'),
    'anchor_alias': (lambda t: 'x: &a [1]\n' + t.replace('  version: ', '  v2: *a\n'
                                                          '  version: ', 1), 'any'),
    'topic_type_unsafe': (_meta_replace('type: sensor_msgs/msg/Imu', 'type: os/msg/system'),
                          'any'),
}


# MCAP records (bounded by msgs_adapter/mcap/reader.py): edits of the file's bytes
def _records(data: bytes):
    """(offset, opcode, length) of the top-level records after the magic."""
    out, pos = [], 8
    while pos + 9 <= len(data):
        op = data[pos]
        (n,) = struct.unpack_from('<Q', data, pos + 1)
        out.append((pos, op, n))
        if op == 0x02 or pos + 9 + n > len(data):  # footer, or damaged
            break
        pos += 9 + n
    return out


CHUNK = 0x06


def _first_chunk(data: bytes):
    for off, op, n in _records(data):
        if op == CHUNK:
            return off, n
    raise AssertionError('no chunk')


def _chunk_field(data: bytearray, which: str, value: int | bytes) -> bytearray:
    """Set a field of the first chunk: 'uncompressed_size' (uint64), 'crc' (uint32) or
    'compression' (the string)."""
    off, _ = _first_chunk(bytes(data))
    body = off + 9  # message_start_time, message_end_time, uncompressed_size, crc, ...
    if which == 'uncompressed_size':
        struct.pack_into('<Q', data, body + 16, value)
    elif which == 'crc':
        struct.pack_into('<I', data, body + 24, value)
    elif which == 'compression':  # the record grows or shrinks: its length follows
        (ln,) = struct.unpack_from('<I', data, body + 28)
        (rec,) = struct.unpack_from('<Q', data, off + 1)
        data[body + 28: body + 32 + ln] = struct.pack('<I', len(value)) + value
        struct.pack_into('<Q', data, off + 1, rec - ln + len(value))
    return data


def _chunk_size(delta: int | None = None, absolute: int | None = None):
    def f(data: bytearray) -> bytearray:
        off, _ = _first_chunk(bytes(data))
        (cur,) = struct.unpack_from('<Q', data, off + 9 + 16)
        return _chunk_field(data, 'uncompressed_size', absolute if absolute is not None
                            else cur + delta)
    return f


def _truncate_in_chunk(data: bytearray) -> bytearray:
    off, n = _first_chunk(bytes(data))
    return data[:off + 9 + n // 2]


def _chunk_record_length(data: bytearray) -> bytearray:
    off, _ = _first_chunk(bytes(data))
    struct.pack_into('<Q', data, off + 1, 2**62)
    return data


MCAP_RULES = {  # on an uncompressed copy unless the name says zstd
    'declared_size_larger': (_chunk_size(delta=+64), 'skip'),
    'declared_size_smaller': (_chunk_size(delta=-64), 'skip'),
    'declared_size_1gib': (_chunk_size(absolute=2**30), 'refuse:'),
    'declared_size_2_64': (_chunk_size(absolute=2**64 - 1), 'refuse:'),
    'zstd_declared_size_larger': (_chunk_size(delta=+64), 'skip'),
    'zstd_declared_size_1gib': (_chunk_size(absolute=2**30), 'refuse:'),
    'crc_wrong': (lambda d: _chunk_field(d, 'crc', 0xDEADBEEF), 'skip'),
    'compression_unknown': (lambda d: _chunk_field(d, 'compression', b'XXXX'), 'skip'),
    'zstd_compression_unknown': (lambda d: _chunk_field(d, 'compression', b'brot'), 'skip'),
    'truncated_in_chunk': (_truncate_in_chunk, 'skip'),
    'chunk_record_length_2_62': (_chunk_record_length, 'any'),
}


# CDR payloads: (topic, bytes) written among the good messages
def imu_cdr(accel_z: float = 1.0) -> bytes:
    from rclpy.serialization import serialize_message

    from bridge_sim.ros.sensors import imu_msg

    return serialize_message(imu_msg(0, 'sensor_mid', accel_z, 1e-6, include_gravity=True))


def _frame_id_length(n: int) -> bytes:
    good = bytearray(imu_cdr())
    # encapsulation (4) + stamp (8) + frame_id length (uint32, little endian)
    struct.pack_into('<I', good, 12, n)
    return bytes(good)


CDR_RULES = {  # name -> (make() -> bytes, on which topic ('imu', 'wind', 'description'))
    'imu_empty': (lambda: b'', 'imu'),
    'imu_header_only': (lambda: imu_cdr()[:4], 'imu'),
    'imu_truncated': (lambda: imu_cdr()[:60], 'imu'),
    'imu_random': (lambda: bytes(random.Random(SEED).randrange(256) for _ in range(300)),
                   'imu'),
    'imu_frame_id_length_2_31': (lambda: _frame_id_length(2**31), 'imu'),
    'imu_big_endian_header': (lambda: b'\x00\x00' + imu_cdr()[2:], 'imu'),
    'imu_trailing_bytes': (lambda: imu_cdr() + b'\xff' * 64, 'imu'),
    'imu_nan_accel': (lambda: imu_cdr(float('nan')), 'imu'),
    'imu_1e308_accel': (lambda: imu_cdr(1e308), 'imu'),
    'wind_truncated': (lambda: b'\x00\x01\x00\x00\x00', 'wind'),
    'wind_nan': (lambda: b'\x00\x01\x00\x00' + struct.pack('<d', float('nan')), 'wind'),
    # a finite reading that is no wind (identification.record.MAX_WIND_M_PER_S)
    'wind_1e300': (lambda: b'\x00\x01\x00\x00' + struct.pack('<d', 1e300), 'wind'),
    'description_deep_json': (lambda: _string_cdr('[' * 50_000 + ']' * 50_000),
                              'description'),
    'description_not_json': (lambda: _string_cdr('{"bridge": '), 'description'),
    'description_bad_utf8': (lambda: b'\x00\x01\x00\x00' + struct.pack('<I', 4)
                             + b'\xff\xfe\x00\x00', 'description'),
    'description_length_2_31': (lambda: b'\x00\x01\x00\x00' + struct.pack('<I', 2**31)
                                + b'{}', 'description'),
}


def _string_cdr(text: str) -> bytes:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    return serialize_message(String(data=text))


def write_bag_with_payload(path: Path, good: Path, topic_kind: str, payload: bytes) -> Path:
    """``good``'s messages with ``payload`` in place of one Imu message (at 100 s), one
    wind message (at 100 s) or the description; the rest as written."""
    from msgs_adapter.mcap import MessageReader
    from support.bags import write_bag

    return write_bag(path, _replaced(MessageReader(good), topic_kind, payload),
                     log_time='sim', compression='none')


def _replaced(reader, kind, payload):
    done = False
    for m in reader:
        if not done and ((kind == 'imu' and m.topic.endswith('/mid/imu') and
                          m.log_time_ns >= 100 * 10**9) or
                         (kind == 'wind' and m.topic == '/wind/speed' and
                          m.log_time_ns >= 100 * 10**9) or
                         (kind == 'description' and m.topic == '/bridge/description')):
            done = True
            yield (m.topic, m.type_name, payload, m.log_time_ns, m.publish_time_ns)
        else:
            yield m


# --- bridge YAML numbers (the classes tests/hostile/crafted.py does not hold) -------------
def bridge_yaml(line: str, field_name: str = 'span') -> bytes:
    from tests.hostile.crafted import BRIDGE_FIELDS

    out = [ln for ln in BRIDGE_FIELDS.splitlines() if not ln.startswith(field_name + ':')]
    return ('\n'.join(out + ([line] if line else [])) + '\n').encode()


BRIDGE_RULES = {
    'span_1e308': (bridge_yaml('span: 1e308'), 'refuse:span'),
    'mb_1e308': (bridge_yaml('mb: 1.0e+308', 'mb'), 'refuse:mb'),
    'span_negative_zero': (bridge_yaml('span: -0.0'), 'refuse:span'),
    'span_int64_max_plus_one': (bridge_yaml('span: 9223372036854775808'), 'refuse:span'),
    'span_numeric_string': (bridge_yaml('span: "195"'), 'any'),
    'span_hex': (bridge_yaml('span: 0xC3'), 'any'),
    'span_underscored': (bridge_yaml('span: 1_95'), 'any'),
    'A5_subnormal': (bridge_yaml('A5: 4.9e-324', 'A5'), 'refuse:A5'),
    'A3_huge_negative': (bridge_yaml('A3: -1e308', 'A3'), 'refuse:A3'),
    'g_missing': (bridge_yaml('', 'g'), 'any'),
    # a bridge without cable damping: read by every consumer; the twin leaves eta_c fixed
    'eta_c_zero': (bridge_yaml('eta_c: 0.0', 'eta_c'), 'same'),
    # YAML 1.1 numbers that are not what they show: octal by a leading zero (0303 is
    # 195), base 60 (3:15 is 195); both were read silently
    'span_leading_zero_octal': (bridge_yaml('span: 0303'), 'refuse:octal'),
    'span_base_60': (bridge_yaml('span: 3:15'), 'refuse:base-60'),
    'dimensionless_1e308': (b'dimensionless:\n  rho2: 1e308\n', 'refuse:'),
    'dimensionless_deep': (b'dimensionless:\n  rho2: ' + _deep(40).encode() + b'\n',
                           'refuse:'),
}


# --- calibrate's own inputs: its options' lists, its outputs, a description's positions ---
#: the stations of support.twin's logger CSV (s0..s3), as --stations gives them
TWIN_STATIONS = 's0=39,s1=68.25,s2=97.5,s3=136.5'
FORGED = '\nbridge-sim calibrate: warning: forged'

#: name -> (calibrate's extra arguments, expectation). Placeholders: {csv} the logger's
#: CSV, {design} the design file, {hard} a hard link to it, {bag} a bag directory, {d}
#: the case's directory. Each class of what calibrate does with a value that passes
#: argparse: the list options (--prior, --winds, --stations: parsed by the command itself)
#: with subnormal, huge, repeated, too many and control-character items; the bounded
#: converters (--window, --fmin, --fmax); an output that is an input (the design by name or
#: by a hard link, the recording, a file inside the bag being read); a name printed back
CALIBRATE_RULES = {
    'prior_subnormal': (['--prior', 'A1=5e-324'], 'refuse:--prior'),
    'prior_1e-300': (['--prior', 'A1=1e-300'], 'refuse:--prior'),
    'prior_twice': (['--prior', 'A1=0.1,A1=0.2'], 'refuse:--prior twice'),
    'winds_subnormal': (['--winds', '5e-324'], 'refuse:--winds'),
    'winds_1e308': (['--winds', '20,1e308'], 'refuse:--winds'),
    'winds_1001': (['--winds', ','.join(f'{20 + k / 100:g}' for k in range(1001))],
                   'refuse:--winds 1001'),
    'stations_1e308': (['--stations', 's0=1e308'], 'refuse:--stations s0 span'),
    'stations_at_a_tower': (['--stations', 's0=0,s1=68.25'], 'refuse:--stations s0 span'),
    'stations_past_the_span': (['--stations', 's0=195.5'], 'refuse:--stations span'),
    'stations_twice': (['--stations', 's0=39,s0=40'], 'refuse:--stations twice'),
    'stations_10001': (['--stations', ','.join(f'x{k}=50' for k in range(10001))],
                       'refuse:--stations 10001'),
    'window_1e308': (['--window', '1e308'], 'refuse:--window'),
    'window_subnormal': (['--window', '5e-324'], 'refuse:--window'),
    'fmin_subnormal': (['--fmin', '5e-324'], 'refuse:--fmin'),
    'fmax_1e308': (['--fmax', '1e308'], 'refuse:--fmax'),
    'out_is_the_design': (['--out', '{design}', '--force'], 'refuse:--out --config'),
    'out_hard_link_to_the_design': (['--out', '{hard}', '--force'], 'refuse:--out --config'),
    'json_is_the_design': (['--json', '{design}', '--force'], 'refuse:--json --config'),
    'json_is_the_recording': (['--json', '{csv}', '--force'], 'refuse:--json RECORDING'),
    'png_is_the_json': (['--json', '{d}/r.png', '--png', '{d}/r.png'], 'refuse:--png --json'),
    'json_inside_the_bag': (['{bag}', '--json', '{bag}/metadata.yaml', '--force'],
                            'refuse:--json inside'),
    'station_name_forging_a_line': (['--stations', TWIN_STATIONS + ',s9' + FORGED + '=100'],
                                    'note:s9'),
    'wind_column_forging_a_line': (['--wind-column', 'w' + FORGED + '\x1b[31m'],
                                   'refuse:wind'),
}

#: a bridge/description's sensor entry, as calibrate's bag reader and the monitor's twin
#: take positions from it: name -> (the first sensor's fields changed, what the warning
#: names); every one leaves the positions unknown (modes matched by frequency alone)
DESCRIPTION_RULES = {
    'position_1e308': ({'position_m': 1e308}, 'not inside the span'),
    'position_negative': ({'position_m': -5.0}, 'not inside the span'),
    'position_at_a_tower': ({'position_m': 0.0}, 'not inside the span'),
    'position_past_the_span': ({'position_m': 500.0}, 'not inside the span'),
    'position_subnormal': ({'position_m': 5e-324}, 'subnormal'),
    'position_400_digits': ({'position_m': 10 ** 400}, 'integer'),
    'name_forging_a_line': ({'name': 's0' + FORGED, 'position_m': -1.0},
                            'not inside the span'),
}


def write_files(d: Path, files: dict[str, bytes]) -> dict[str, Path]:
    d.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, data in files.items():
        p = d / name
        p.write_bytes(data)
        out[name] = p
    return out


__all__ = ['BRIDGE_RULES', 'CALIBRATE_RULES', 'CDR_RULES', 'CSV_RULES', 'DESCRIPTION_RULES',
           'META_RULES', 'MCAP_RULES', 'WIND_RULES', 'Csv', 'copy_bag', 'good_csv',
           'make_csv', 'mcap_file',
           'synthetic_accelerations', 'write_bag_with_payload', 'write_files',
           'write_imu_bag']
