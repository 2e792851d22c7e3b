"""Type stubs of the extension module (called through spheropod/__init__.py)."""

from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

PARAM_NAMES: List[str]
BOUNDS: Dict[str, Tuple[float, float]]
ENVIRONMENTS: Dict[str, float]
DESTINATIONS: Dict[str, float]
FORCE_CAPS: List[float]
LANE_WIDTH: int
VERSION: str
MAX_SHOWN: int
WORLD_FIELDS: Dict[str, float]

def loss_and_grad(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: Union[float, str],
    steps: Optional[Union[int, str]] = None,
    friction_time: Optional[Union[float, str]] = None,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    world: Optional[Dict[str, Union[float, str]]] = None,
    bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def simulate(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: Union[float, str],
    steps: Optional[Union[int, str]] = None,
    friction_time: Optional[Union[float, str]] = None,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    world: Optional[Dict[str, Union[float, str]]] = None,
    bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None,
) -> Dict[str, Any]: ...
def grad_world(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: Union[float, str],
    steps: Optional[Union[int, str]] = None,
    friction_time: Optional[Union[float, str]] = None,
    model: str = "spec",
    controller: str = "cpg",
    world: Optional[Dict[str, Union[float, str]]] = None,
    bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None,
) -> Dict[str, npt.NDArray[np.float64]]: ...
def check_shape(shape: Tuple[int, ...], field: str) -> None: ...
def to_theta(raw: npt.NDArray[np.float64], bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None) -> npt.NDArray[np.float64]: ...
def to_raw(theta: npt.NDArray[np.float64], bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None) -> npt.NDArray[np.float64]: ...
def optimize_json(
    gravity: Union[float, str],
    force_cap: Union[float, str],
    seed: Union[int, str],
    method: str = "multistart",
    iters: Optional[Union[int, str]] = None,
    steps: Optional[Union[int, str]] = None,
    budget: Optional[Union[float, str]] = None,
    final_design: str = "last",
    grad_clip: Optional[Union[float, str]] = None,
    study_seed: Optional[Union[int, str]] = None,
    friction_time: Optional[Union[float, str]] = None,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    world: Optional[Dict[str, Union[float, str]]] = None,
    bounds: Optional[Dict[str, Tuple[Union[float, str], Union[float, str]]]] = None,
) -> str: ...
def read_store_json(path: str) -> str: ...
def main(argv: List[str]) -> int: ...
def set_lanes(width: Optional[int] = None) -> Optional[int]: ...
def lanes() -> int: ...
def rust_batch_seconds(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: Union[float, str],
    steps: Optional[Union[int, str]] = None,
    repeats: int = 5,
) -> List[float]: ...
