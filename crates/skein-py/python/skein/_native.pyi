"""Type stubs of skein's extension module (the API is `skein`, which wraps these)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class ScenarioError(ValueError): ...
class RunFolderError(ValueError): ...

F64 = npt.NDArray[np.float64]

class Plan:
    """A planner's outcome: the status and, when solved, the exact trajectory."""

    @staticmethod
    def hold(t: float, p: F64) -> Plan:
        """A plan that holds still at `p` (m) from time `t` (s)."""
    @property
    def status(self) -> str:
        """"solved", "infeasible_start", "infeasible" or "failed"."""
    @property
    def reason(self) -> Optional[str]:
        """Why it is not solved (None when solved)."""
    @property
    def solved(self) -> bool: ...
    @property
    def cost(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def check(self) -> Optional[Dict[str, float]]:
        """speed_ratio, accel_ratio, jerk_ratio (max ‖·‖ / limit) and region_violation (m)."""
    @property
    def separation(self) -> Optional[float]:
        """Switching plans: the smallest previous-plan separation over the corridors (m)."""
    @property
    def t0(self) -> Optional[float]: ...
    @property
    def t1(self) -> Optional[float]: ...
    def sample(self, dt: float = 0.01) -> Dict[str, F64]:
        """Exact samples every `dt` s from t0 to t1: t (n,), p, v, a, j (n, 3)."""

def iris(
    obstacles: Sequence[F64],
    sample: F64,
    domain_a: F64,
    domain_b: F64,
    *,
    boxes: Sequence[bool] = ...,
    iteration_limit: int = 100,
    termination_threshold: float = 2e-2,
    relative_termination_threshold: float = 1e-3,
    initial_radius: float = 1e-2,
    remove_redundant: bool = False,
) -> Dict[str, Any]: ...
def mvie(a: F64, b: F64) -> Dict[str, Any]: ...
def plan_leader(
    start: F64,
    target: F64,
    limits_vaj: F64,
    region_a: Optional[F64] = None,
    region_b: Optional[F64] = None,
    *,
    t0: float = 0.0,
    t_offset: float = 0.0,
    steps: Optional[int] = None,
    horizon: Optional[float] = None,
    q_p: Optional[float] = None,
    q_v: Optional[float] = None,
    q_a: Optional[float] = None,
    r: Optional[float] = None,
    formulation: str = "riccati",
) -> Plan: ...
def plan_switch(
    start: F64,
    slot: F64,
    limits_vaj: F64,
    region_a: Optional[F64] = None,
    region_b: Optional[F64] = None,
    *,
    previous: Optional[Plan] = None,
    neighbours: List[Tuple[int, Plan]] = ...,
    me: int = 1,
    radius: float = 0.1,
    margin: float = 0.02,
    t0: float = 0.0,
    t_offset: float = 0.0,
    steps: Optional[int] = None,
    horizon: Optional[float] = None,
    q_p: Optional[float] = None,
    q_v: Optional[float] = None,
    q_a: Optional[float] = None,
    r: Optional[float] = None,
    running_position: Optional[float] = None,
    formulation: str = "riccati",
) -> Plan: ...
def run(
    text: str,
    name: Union[str, PathLike[str]],
    *,
    json: bool = False,
    out: Optional[Union[str, PathLike[str]]] = None,
    reproducible: bool = False,
) -> Dict[str, Any]: ...
def load(dir: Union[str, PathLike[str]]) -> Dict[str, Any]: ...
def scenario_json(path: Union[str, PathLike[str]]) -> str: ...
