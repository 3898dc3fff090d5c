"""Type stubs of the Rust extension qimpc._qimpc."""

import os
import pathlib
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Vector = Union[npt.ArrayLike, Sequence[float]]
_Path = Union[str, "os.PathLike[str]"]

class Circuit:
    """A variational circuit: `qubits` qubits, `layers` layers of RX RY RZ
    rotations, the input encoding and the entangler, read out as <Z_w> on
    the `readout` qubits. `shots=0` gives exact expectation values; with
    shots the readouts (and parameter-shift gradients) are sampled from a
    generator seeded by `seed`."""

    def __init__(
        self,
        qubits: int,
        layers: int = 2,
        *,
        encoding: str = "rxyz",
        entangler: str = "ring",
        reupload: bool = False,
        readout: Optional[Sequence[int]] = None,
        gradient: Optional[str] = None,
        shots: int = 0,
        seed: int = 0,
    ) -> None: ...
    @property
    def qubits(self) -> int: ...
    @property
    def layers(self) -> int: ...
    @property
    def n_params(self) -> int: ...
    @property
    def readout(self) -> List[int]: ...
    @property
    def shots(self) -> int: ...
    @property
    def gradient(self) -> str: ...
    def expval(self, x: _Vector, params: _Vector) -> npt.NDArray[np.float64]:
        """The readouts <Z_w> at the normalised input `x` and `params`."""
    def jacobian(
        self, x: _Vector, params: _Vector
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(expvals (m,), d_params (m, 3nL), d_x (m, len(x)))."""
    def vjp(
        self, x: _Vector, params: _Vector, cotangent: _Vector
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(expvals, gradient in params (3nL,), gradient in x (len(x),)) of
        sum_w cotangent_w <Z_w>."""
    def draw(
        self,
        x: Optional[_Vector] = None,
        params: Optional[_Vector] = None,
        decimals: Optional[int] = 2,
    ) -> str:
        """The circuit as text, laid out as PennyLane's qml.draw."""

class Policy:
    """A trained VQC policy (policy.json)."""

    @staticmethod
    def load(path: _Path) -> "Policy":
        """Reads a policy.json."""
    @staticmethod
    def from_json(text: str) -> "Policy":
        """Parses the JSON text of a policy.json."""
    def save(self, path: _Path) -> None:
        """Writes it to `path` (atomically)."""
    def to_json(self) -> str:
        """The JSON text of the policy file."""
    def act(self, x: _Vector) -> npt.NDArray[np.float64]:
        """The controls for the plant state `x` (one value per state)."""
    def draw(self, x: _Vector, decimals: Optional[int] = 2) -> str:
        """The circuit drawn at plant state `x` with the trained parameters."""
    def evaluate(self, fmu: _Path, **kwargs: Any) -> Any:
        """Runs the policy frozen in closed loop with `fmu` (a qimpc.Run)."""
    def export_controller(
        self,
        path: _Path,
        plant: Optional[_Path] = None,
        kind: str = "policy",
        library: Optional[_Path] = None,
        config: Optional[_Path] = None,
    ) -> "pathlib.Path":
        """Writes the controller as an FMI 2.0 CS FMU; returns the path."""
    @property
    def states(self) -> List[str]: ...
    @property
    def controls(self) -> List[str]: ...
    @property
    def parameters(self) -> npt.NDArray[np.float64]: ...
    @property
    def plant(self) -> Tuple[str, str]: ...
    @property
    def trained(self) -> Tuple[str, int]: ...
    @property
    def path(self) -> Optional[str]: ...

class SettingsBox:
    """The resolved settings of one run (opaque)."""

def settings(fmu: _Path, **keywords: Any) -> SettingsBox:
    """The settings of a run from the CLI's flags as keywords."""

def run_settings(
    settings: SettingsBox, progress: Optional[Callable[[int, int], None]] = None
) -> Dict[str, Any]:
    """Runs the job; the raw results (qimpc.Run shapes them)."""

def resolved_config(settings: SettingsBox, json: bool = False) -> str:
    """The fully resolved configuration as TOML (or, json=True, JSON) text."""

def export_system(plant: _Path, controller: _Path, out: _Path) -> "pathlib.Path":
    """Writes the SSP archive of the closed loop; returns `out`."""

def cosim_columns(
    ssp: _Path,
    scheme: str = "feedthrough",
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    step_size: Optional[float] = None,
    max_rows: Optional[int] = None,
) -> List[Tuple[str, npt.NDArray[np.float64]]]:
    """The columns of the co-simulation of an SSP system (qimpc.cosim shapes them)."""

BUNDLED_CONTROLLER: bool
"""Whether this build carries the controller library (the wheel does)."""

def simulate_columns(
    fmu: _Path,
    start_time: Optional[float] = None,
    stop_time: Optional[float] = None,
    output_interval: Optional[float] = None,
    relative_tolerance: Optional[float] = None,
    start_values: Sequence[Tuple[str, str]] = (),
    input: Optional[Tuple[List[str], List[float], List[List[float]]]] = None,
    output: Optional[List[str]] = None,
    max_rows: Optional[int] = None,
    interface: Optional[str] = None,
    solver: str = "bdf",
    debug_logging: bool = False,
    early_return: bool = False,
) -> List[Tuple[str, Any]]:
    """The columns of one FMU's simulation (qimpc.simulate shapes them)."""

def info(fmu: _Path) -> Dict[str, Any]:
    """What an FMU declares, with fmpy's names (qimpc.info wraps it)."""

class _Controller:
    """The run's controller stepped from outside (qimpc.Controller wraps it)."""
    def __init__(self, settings: SettingsBox, seed: int = 0) -> None: ...
    def make_step(self, x: _Vector) -> npt.NDArray[np.float64]: ...
    @property
    def predicted(
        self,
    ) -> Optional[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]: ...
    def reset(self) -> None: ...
    @property
    def kind(self) -> str: ...
    @property
    def states(self) -> List[str]: ...
    @property
    def controls(self) -> List[str]: ...
    @property
    def dt(self) -> float: ...
    @property
    def t0(self) -> float: ...
    @property
    def k(self) -> int: ...
    @property
    def parameters(self) -> npt.NDArray[np.float64]: ...
