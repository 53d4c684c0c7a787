"""Bridge files (YAML, SI units, or the paper's dimensionless groups): read through the
one input path (bounded size and depth, UTF-8, no aliases, no FIFO or device), then
validated field by field by the physics (``params_from_document``)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from bridge_sim.io.input import InputError, read_yaml
from bridge_sim.physics.model.dimensionless import params_from_document
from bridge_sim.physics.model.params import BridgeParams, ParameterError

MAX_BRIDGE_BYTES = 64 * 1024  # a bridge file is a short mapping of numbers


def read_bridge_yaml(path: str | Path, flag: str = '--config'):
    """The parsed document of a bridge file; every failure is one ParameterError."""
    try:
        return read_yaml(path, what='bridge file', max_bytes=MAX_BRIDGE_BYTES, flag=flag)
    except InputError as exc:
        raise ParameterError(str(exc)) from None


def load_params(path: str | Path | None = None, flag: str = '--config'):
    """The bridge in ``path``, or the paper's case study when ``path`` is None/empty: a
    BridgeParams, or a DimensionlessParams for a file with a ``dimensionless`` key."""
    if path is None or (isinstance(path, str) and not path):
        return BridgeParams.case_study()
    return params_from_document(read_bridge_yaml(path, flag), source=str(path))


def paper_groups():
    """The paper's printed dimensionless groups, from the file shipped with the package."""
    ref = resources.files('bridge_sim') / 'config' / 'paper_dimensionless.yaml'
    with resources.as_file(ref) as p:
        return load_params(p)


def bridge_text(params: BridgeParams, header=()) -> str:
    """A bridge file of ``params`` in the format every command reads (``load_params``):
    ``#`` lines of ``header`` first, then the ``bridge:`` mapping, one field a line at
    full precision (Python's shortest round-trip form) with its unit."""
    if not isinstance(params, BridgeParams):
        raise ParameterError('only an SI bridge (BridgeParams) can be written as a bridge '
                             'file here')
    units = BridgeParams.field_units()
    lines = [f'# {line}'.rstrip() for text in header for line in str(text).splitlines()]
    lines.append('bridge:')
    width = max(len(n) for n in units) + 2
    for name, value in params.inputs().items():
        lines.append(f'  {(name + ":").ljust(width)} {float(value)!r}  # [{units[name]}]')
    return '\n'.join(lines) + '\n'


def write_bridge(params: BridgeParams, path, header=(), *, force: bool = False,
                 flag: str = '--out') -> Path:
    """Write ``bridge_text(params, header)`` to ``path`` atomically (the file rules of
    ``io.output``: nothing overwritten without ``force``)."""
    from bridge_sim.io.output import write_file_atomic

    return write_file_atomic(path, bridge_text(params, header), force=force, flag=flag)
