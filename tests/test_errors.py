"""One error base per subsystem (issue 20): every user-facing error class derives from
exactly one of the bases in bridge_sim.errors or msgs_adapter.errors, never from the
bare BridgeSimError, and the recording/view layers' errors derive from no bridge_sim
class (msgs_adapter sits below the application)."""
from __future__ import annotations

import importlib
import inspect
import pkgutil

import bridge_sim
import msgs_adapter
from bridge_sim import errors as E
from bridge_sim.identification import IdentificationError
from msgs_adapter import errors as AE

BASES = {
    'bridge_sim.physics': E.PhysicsError,
    'bridge_sim.sim': E.SimError,
    'bridge_sim.analysis': E.AnalysisError,
    'bridge_sim.ensemble': E.AnalysisError,
    'bridge_sim.calibration': E.AnalysisError,  # the twin: beside analysis (issue 32)
    'bridge_sim.ros': E.RosError,
    'bridge_sim.cli': E.CliError,
    'bridge_sim.io': E.IoError,
    'bridge_sim.identification': IdentificationError,
    'msgs_adapter.mcap': AE.RecordingError,
    'msgs_adapter.rerun': AE.ViewError,
}
SKIP = ('bridge_sim.cli.main',)  # imports every command lazily; nothing of its own


def _error_classes():
    for pkg in (bridge_sim, msgs_adapter):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):
            if info.name.startswith(SKIP):
                continue
            try:
                mod = importlib.import_module(info.name)
            except ImportError:  # an optional dependency this machine lacks
                continue
            for _, cls in inspect.getmembers(mod, inspect.isclass):
                if cls.__module__ == info.name and issubclass(cls, Exception) and (
                        issubclass(cls, (E.BridgeSimError, AE.AdapterError))):
                    yield info.name, cls


def test_every_error_has_its_subsystem_base():
    found = list(_error_classes())
    assert len(found) >= 25  # the classes of issue 20's census: a vacuous walk fails
    for module, cls in found:
        if module in ('bridge_sim.errors', 'msgs_adapter.errors'):
            continue
        want = next(b for prefix, b in BASES.items() if module.startswith(prefix))
        assert issubclass(cls, want), f'{module}.{cls.__name__} should derive from {want}'


def test_recording_errors_do_not_derive_from_the_application():
    from msgs_adapter.mcap.errors import McapFileError

    assert not issubclass(McapFileError, E.BridgeSimError)
    assert issubclass(McapFileError, AE.RecordingError)
