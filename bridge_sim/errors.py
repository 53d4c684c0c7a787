"""The error bases of bridge_sim, one per subsystem. Every error a user sees derives from
one of them (or from ``msgs_adapter.errors.AdapterError``, the recording and view
layers' own base) and says what is wrong and what to do; ``USER_ERRORS`` in
``bridge_sim.failures`` is what the CLI and the node catch.

    BridgeSimError
    +-- PhysicsError     bad bridge parameters, a diverging integration, continuation
    +-- SimError         the running simulation without ROS: runtime, monitoring, alarms
    +-- AnalysisError    validate, analyze, sweeps, the calibrated twin (the analysis,
                         ensemble and calibration layers)
    +-- RosError         the node, the recorder, the replayer, the wind publisher
    +-- CliError         a command's own input checks
    +-- IoError          a file that cannot be read or written safely (bridge_sim.io)
    +-- IdentificationError  modal identification and the forecast
                         (bridge_sim.identification, defined there: it knows no model)
"""


class BridgeSimError(Exception):
    """Base of bridge_sim's errors: the message says what is wrong and what to do."""


class PhysicsError(BridgeSimError):
    """The model cannot be built or run as asked (``bridge_sim.physics``)."""


class SimError(BridgeSimError):
    """The running simulation cannot be set up or changed as asked (``bridge_sim.sim``)."""


class AnalysisError(BridgeSimError):
    """An analysis cannot be carried out (``bridge_sim.analysis``, ``bridge_sim.ensemble``,
    ``bridge_sim.calibration``)."""


class RosError(BridgeSimError):
    """The ROS side cannot do what was asked (``bridge_sim.ros``)."""


class CliError(BridgeSimError):
    """A command's arguments or input files are refused (``bridge_sim.cli``)."""


class IoError(BridgeSimError):
    """A file cannot be read or written under the file rules (``bridge_sim.io``)."""
