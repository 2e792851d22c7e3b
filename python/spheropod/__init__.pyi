"""Type stubs of spheropod (see __init__.py for the docstrings)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Tuple, TypedDict, Union

from typing_extensions import Unpack

import numpy as np
import numpy.typing as npt

__version__: str
PARAM_NAMES: Tuple[str, ...]
BOUNDS: Dict[str, Tuple[float, float]]
ENVIRONMENTS: Dict[str, float]
DESTINATIONS: Dict[str, float]
FORCE_CAPS: Tuple[float, ...]
LANE_WIDTH: int
WORLD_FIELDS: Dict[str, float]

class World(TypedDict, total=False):
    """The world's keyword arguments (WORLD_FIELDS): each None or left out for SPEC's value."""

    slope: Optional[float]
    mu: Optional[float]
    total_mass: Optional[float]
    density_ratio: Optional[float]
    kp: Optional[float]
    kd: Optional[float]
    h_ref: Optional[float]
    contact_stiffness: Optional[float]
    contact_damping: Optional[float]
    cpg_frequency: Optional[float]
    weight_height: Optional[float]
    weight_posture: Optional[float]
    weight_bounce: Optional[float]
    weight_energy: Optional[float]

Gravity = Union[float, str]

def loss_and_grad(
    designs: npt.ArrayLike,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
    **world: Unpack[World],
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def simulate(
    designs: npt.ArrayLike,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
    **world: Unpack[World],
) -> Dict[str, Any]: ...
def grad_world(
    designs: npt.ArrayLike,
    gravity: Gravity,
    force_cap: float,
    steps: int = 2000,
    friction_time: Optional[float] = None,
    *,
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
    **world: Unpack[World],
) -> Dict[str, npt.NDArray[np.float64]]: ...
def to_theta(raw: npt.ArrayLike, bounds: Optional[Dict[str, Tuple[float, float]]] = None) -> npt.NDArray[np.float64]: ...
def to_raw(theta: npt.ArrayLike, bounds: Optional[Dict[str, Tuple[float, float]]] = None) -> npt.NDArray[np.float64]: ...
def optimize(
    gravity: Gravity,
    force_cap: float,
    seed: int,
    method: str = "multistart",
    *,
    iters: Optional[int] = None,
    steps: int = 2000,
    budget: Optional[float] = None,
    final_design: str = "last",
    grad_clip: Optional[float] = None,
    study_seed: int = 0,
    friction_time: Optional[float] = None,
    engine: str = "lanes",
    model: str = "spec",
    controller: str = "cpg",
    bounds: Optional[Dict[str, Tuple[float, float]]] = None,
    **world: Unpack[World],
) -> Dict[str, Any]: ...
def read_store(path: Union[str, bytes, "PathLike[str]", "PathLike[bytes]"]) -> Any: ...
def main(argv: Optional[List[Union[str, bytes]]] = None) -> int: ...

def set_lanes(width: Optional[int] = None) -> Optional[int]: ...
def lanes() -> int: ...
