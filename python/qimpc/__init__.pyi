from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union
import os

import numpy as np

from ._qimpc import Circuit as Circuit, Policy as Policy, __version__ as __version__
from ._run import Run as Run, RunFailed as RunFailed
from ._system import cosim as cosim, export_system as export_system
from ._controller import Controller as Controller, Prediction as Prediction
from ._simulate import (
    ModelDescription as ModelDescription,
    ScalarVariable as ScalarVariable,
    info as info,
    simulate as simulate,
)

_Path = Union[str, "os.PathLike[str]"]

def run(
    fmu: _Path,
    mode: Optional[str] = None,
    seeds: Optional[int] = None,
    config: Optional[_Path] = None,
    *,
    progress: Union[bool, Callable[[int, int], None]] = False,
    model: Optional[_Path] = None,
    horizon: Optional[int] = None,
    iterations: Optional[int] = None,
    warmup: Optional[int] = None,
    layers: Optional[int] = None,
    qubits: Optional[int] = None,
    map: Optional[str] = None,
    shots: Optional[int] = None,
    epsilon: Optional[float] = None,
    delta: Optional[float] = None,
    optimizer: Optional[str] = None,
    lr: Optional[float] = None,
    steps: Optional[int] = None,
    step_size: Optional[float] = None,
    episodes: Optional[int] = None,
    init_policy: Optional[_Path] = None,
    evaluate: bool = False,
    out: Optional[_Path] = None,
    controls: Optional[List[str]] = None,
    states: Optional[List[str]] = None,
    target: Optional[Mapping[str, float]] = None,
    bounds: Optional[Mapping[str, Sequence[float]]] = None,
    weights: Optional[Mapping[str, float]] = None,
    rate_weights: Optional[Mapping[str, float]] = None,
    comfort: Optional[Mapping[str, Sequence[float]]] = None,
    param: Optional[Mapping[str, Union[float, bool, str]]] = None,
    model_param: Optional[Mapping[str, Union[float, bool, str]]] = None,
    reference: Optional[_Path] = None,
    disturbance: Optional[_Path] = None,
    forecast: Optional[str] = None,
    constraint: Optional[Mapping[str, Tuple[Optional[float], Optional[float]]]] = None,
    estimation: Optional[bool] = None,
    allow_large: bool = False,
    quiet: bool = False,
) -> Run: ...
def resolved_config(
    fmu: _Path,
    mode: Optional[str] = None,
    seeds: Optional[int] = None,
    config: Optional[_Path] = None,
    *,
    as_toml: bool = False,
    **overrides: Any,
) -> Union[Dict[str, Any], str]: ...
def plot(result: Union[Run, np.ndarray], names: Optional[Sequence[str]] = None, **options: Any) -> Any: ...
def grid(**axes: Sequence[Any]) -> List[Dict[str, Any]]: ...
def sweep(
    jobs: Union[Mapping[str, Sequence[Any]], Iterable[Mapping[str, Any]]],
    backend: str = "local",
    *,
    address: Optional[str] = None,
    workers: Optional[int] = None,
    progress: bool = True,
    out: Optional[_Path] = None,
    **common: Any,
) -> np.ndarray: ...
