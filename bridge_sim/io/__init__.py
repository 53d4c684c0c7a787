"""The one way bridge-sim reads and writes files (issue 22).

- ``bridge_sim.io.output``: every file or directory a command writes: checked before any
  work (``check_output_file``, ``check_output_dir``), written atomically
  (``atomic_output``, ``write_file_atomic``); numbers made JSON-safe (``finite_or_none``);
- ``bridge_sim.io.input``: every file a command or the node reads: no FIFO or device,
  bounded size and depth, UTF-8, YAML without aliases (``read_bytes``, ``read_text``,
  ``read_yaml``, ``read_json``), and ``bridge_sim.io.schema`` for types and values;
- the formats: ``bridge`` (bridge files), ``wind`` (wind CSVs), ``branch`` (continuation
  branches); sweep caches (bridge_sim.ensemble.execute) and bags (msgs_adapter.mcap) use
  the same core;
- ``bridge_sim.io.work``: ``inputs_checked()``, called by each command once every input
  has passed, before the first piece of work.

The physics never imports this package (tests/test_architecture.py): it gets and returns
plain data. The file rules are stated for users in docs/hardening.md.
"""
from bridge_sim.io.input import InputError, read_bytes, read_json, read_text, read_yaml
from bridge_sim.io.output import (
    OutputError,
    atomic_output,
    check_output_dir,
    check_output_file,
    finite_or_none,
    write_file_atomic,
)
from bridge_sim.io.paths import NAME_MAX, PATH_MAX, PathError, check_name
from bridge_sim.io.work import CHECK_ONLY_ENV, InputsChecked, inputs_checked

__all__ = ['CHECK_ONLY_ENV', 'NAME_MAX', 'PATH_MAX', 'InputError', 'InputsChecked',
           'OutputError', 'PathError', 'atomic_output', 'check_name', 'check_output_dir',
           'check_output_file', 'finite_or_none', 'inputs_checked', 'read_bytes',
           'read_json', 'read_text', 'read_yaml', 'write_file_atomic']
