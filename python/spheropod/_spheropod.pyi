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

def loss_and_grad(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: float,
    steps: Optional[int] = None,
    friction_time: Optional[float] = None,
    engine: str = "lanes",
    model: str = "spec",
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def simulate(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: float,
    steps: Optional[int] = None,
    friction_time: Optional[float] = None,
    engine: str = "lanes",
    model: str = "spec",
) -> Dict[str, Any]: ...
def to_theta(raw: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def to_raw(theta: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def optimize_json(
    gravity: Union[float, str],
    force_cap: float,
    seed: int,
    method: str = "multistart",
    iters: Optional[int] = None,
    steps: Optional[int] = None,
    budget: Optional[float] = None,
    final_design: str = "last",
    grad_clip: Optional[float] = None,
    study_seed: Optional[int] = None,
    friction_time: Optional[float] = None,
    engine: str = "lanes",
    model: str = "spec",
) -> str: ...
def read_store_json(path: str) -> str: ...
def main(argv: List[str]) -> int: ...
def rust_batch_seconds(
    designs: npt.NDArray[np.float64],
    gravity: Union[float, str],
    force_cap: float,
    steps: Optional[int] = None,
    repeats: int = 5,
) -> List[float]: ...
