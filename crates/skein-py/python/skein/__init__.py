"""skein from Python.

Formation flight of rotorcraft swarms (Zhou, Lai, Cui, Chen): skein's IRIS regions in 3-D and in
4-D position-time, the maximum-volume inscribed ellipsoid, the virtual leader's MPC and the
switching planner to the sets T_i, and whole runs of scenario files, with NumPy arrays in and out.

Units are SI (m, s, m/s, m/s², m/s³) in a right-handed world frame with z up; in 4-D the fourth
coordinate is time (s).

    >>> import numpy as np, skein
    >>> room = skein.Box([0, 0, 0], [4, 4, 2])
    >>> region = skein.iris([skein.Box([1.8, 1.8, 0], [2.2, 2.2, 2])], [1.0, 2.0, 1.0], room)
    >>> bool(region.contains([1.0, 2.0, 1.0])), bool(region.contains([2.0, 2.0, 1.0]))
    (True, False)

Errors: bad arguments raise ``ValueError`` naming the argument (``"obstacles[2]: ..."``); a
scenario skein refuses raises :class:`ScenarioError` (a ``ValueError``) with the one-line message
``skein run`` prints; a folder that is not a run folder raises :class:`RunFolderError`. The GIL
is released while skein computes.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import Plan, RunFolderError, ScenarioError, __version__

__all__ = [
    "Box",
    "Ellipsoid",
    "Plan",
    "Region",
    "Run",
    "RunFolderError",
    "ScenarioError",
    "iris",
    "load",
    "mvie",
    "plan_leader",
    "plan_switch",
    "read_scenario",
    "run",
    "__version__",
]

ArrayLike = Any


def _floats(x: ArrayLike, field: str, ndim: int) -> np.ndarray:
    """x as a C-contiguous float64 array of `ndim` dimensions, or ValueError naming `field`."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{field}: not an array of numbers ({e})") from None
    if a.ndim != ndim:
        raise ValueError(f"{field}: has shape {a.shape}, expected {ndim} dimension(s)")
    if not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise ValueError(f"{field}{''.join(f'[{i}]' for i in bad)}: must be finite, got {a[bad]}")
    return a


class Box:
    """An axis-aligned box [lo, hi] (m; in 4-D the last axis is time, s).

    Every ``hi[k]`` must exceed ``lo[k]``: a box with an empty or inverted extent is refused.
    """

    __slots__ = ("lo", "hi", "_vertices", "_pair", "_faces")

    def __init__(self, lo: ArrayLike, hi: ArrayLike, *, field: str = "box") -> None:
        lo_a = _floats(lo, f"{field}.min", 1)
        hi_a = _floats(hi, f"{field}.max", 1)
        if lo_a.shape != hi_a.shape:
            raise ValueError(f"{field}: min has {lo_a.size} coordinates, max has {hi_a.size}")
        for k in range(lo_a.size):
            if not hi_a[k] > lo_a[k]:
                raise ValueError(
                    f"{field}.max[{k}]: must exceed min[{k}] = {lo_a[k]} "
                    f"(a box needs positive extent on every axis), got {hi_a[k]}"
                )
        self.lo = lo_a
        self.hi = hi_a
        d = lo_a.size
        upper = ((np.arange(1 << d)[:, None] >> np.arange(d)) & 1).astype(bool)
        self._vertices = np.ascontiguousarray(np.where(upper, hi_a, lo_a))
        self._pair = np.ascontiguousarray(np.vstack([lo_a, hi_a]))
        a = np.zeros((2 * d, d))
        a[0::2][np.arange(d), np.arange(d)] = 1.0
        a[1::2][np.arange(d), np.arange(d)] = -1.0
        b = np.empty(2 * d)
        b[0::2], b[1::2] = hi_a, -lo_a
        self._faces = (a, b)

    @property
    def dim(self) -> int:
        return int(self.lo.size)

    def vertices(self) -> np.ndarray:
        """The 2^D corners, shape (2^D, D) (a copy)."""
        return self._vertices.copy()

    def halfspaces(self) -> Tuple[np.ndarray, np.ndarray]:
        """(A, b) with {x : A x ≤ b} the box, faces in skein's order (+x, −x, +y, −y, …)."""
        return self._faces[0].copy(), self._faces[1].copy()

    def __repr__(self) -> str:
        return f"Box({self.lo.tolist()}, {self.hi.tolist()})"


@dataclass(frozen=True)
class Ellipsoid:
    """E = {C u + d : ‖u‖ ≤ 1}; C is lower-triangular with a positive diagonal."""

    C: np.ndarray
    d: np.ndarray
    volume: float

    def contains(self, x: ArrayLike, tol: float = 0.0) -> bool:
        u = np.linalg.solve(self.C, np.asarray(x, dtype=np.float64) - self.d)
        return bool(np.linalg.norm(u) <= 1.0 + tol)


@dataclass(frozen=True)
class Region:
    """An obstacle-free convex region {x : A x ≤ b} with its inscribed ellipsoid.

    ``A`` (m, D) and ``b`` (m,) are the domain's faces and the separating planes (redundant faces
    removed when grown with ``remove_redundant=True``); ``C``, ``d`` and ``volume`` describe the
    maximum-volume inscribed ellipsoid (m³, or m³·s in 4-D); ``iterations`` counts IRIS's
    alternations and ``faces_raw`` the faces before any removal.
    """

    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    d: np.ndarray
    volume: float
    iterations: int
    faces_raw: int

    @property
    def ellipsoid(self) -> Ellipsoid:
        return Ellipsoid(self.C, self.d, self.volume)

    @property
    def dim(self) -> int:
        return int(self.A.shape[1])

    def contains(self, x: ArrayLike, tol: float = 0.0) -> bool:
        """Whether A x ≤ b + tol."""
        return bool(np.all(self.A @ np.asarray(x, dtype=np.float64) <= self.b + tol))


def _halfspaces(obj: Any, field: str, dim: Optional[int]) -> Tuple[np.ndarray, np.ndarray]:
    """(A, b) from a Box, an (A, b) pair, a (lo, hi) pair, a Region or a Drake HPolyhedron
    (`dim`, when given, is the dimension a box must have)."""
    if isinstance(obj, Box):
        if dim is not None and obj.dim != dim:
            raise ValueError(f"{field}: a {obj.dim}-D box, the points are {dim}-D")
        return obj._faces
    if isinstance(obj, Region):
        return obj.A, obj.b
    if callable(getattr(obj, "A", None)) and callable(getattr(obj, "b", None)):  # Drake's HPolyhedron
        return _floats(obj.A(), f"{field}.A", 2), _floats(obj.b(), f"{field}.b", 1)
    if isinstance(obj, Mapping) and set(obj) == {"min", "max"}:
        return _halfspaces(Box(obj["min"], obj["max"], field=field), field, dim)
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        first = np.asarray(obj[0])
        if first.ndim == 2:
            return _floats(obj[0], f"{field}.A", 2), _floats(obj[1], f"{field}.b", 1)
        return _halfspaces(Box(obj[0], obj[1], field=field), field, dim)
    raise ValueError(
        f"{field}: expected a skein.Box, a (lo, hi) or (A, b) pair, a Region or an HPolyhedron, got {type(obj).__name__}"
    )


def _obstacle(obj: Any, field: str, dim: int) -> Tuple[np.ndarray, bool]:
    """An obstacle for the native call: a box as its (min, max) rows and True, or the vertices
    (n, D) and False, from a Box, a {"min", "max"} dict, a vertex array or a Drake VPolytope
    (whose vertices() are D × n)."""
    if type(obj) is Box:  # the common case first: no conversion at all
        if obj.lo.size != dim:
            raise ValueError(f"{field}: a {obj.dim}-D box, the sample is {dim}-D")
        return obj._pair, True
    if isinstance(obj, Mapping) and set(obj) == {"min", "max"}:
        return _obstacle(Box(obj["min"], obj["max"], field=field), field, dim)
    if isinstance(obj, Box):
        return _obstacle(Box(obj.lo, obj.hi, field=field), field, dim)
    if callable(getattr(obj, "vertices", None)):  # Drake's VPolytope: one column per vertex
        v = _floats(obj.vertices(), field, 2).T
    elif callable(getattr(obj, "A", None)):
        raise ValueError(f"{field}: give obstacles by their vertices (Drake: VPolytope(hpolyhedron)) or as skein.Box")
    else:
        v = _floats(obj, field, 2)
    v = np.ascontiguousarray(v, dtype=np.float64)
    if v.shape[0] == 0:
        raise ValueError(f"{field}: has no vertices")
    if v.shape[1] != dim:
        raise ValueError(f"{field}: vertices have {v.shape[1]} coordinates, the sample has {dim}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{field}: must be finite")
    return v, False


def iris(
    obstacles: Sequence[Any],
    sample: ArrayLike,
    domain: Any,
    *,
    iteration_limit: int = 100,
    termination_threshold: float = 2e-2,
    relative_termination_threshold: float = 1e-3,
    initial_radius: float = 1e-2,
    remove_redundant: bool = False,
) -> Region:
    """Grows an obstacle-free convex region around `sample` (IRIS, Deits & Tedrake 2015).

    The arguments follow Drake's ``Iris(obstacles, sample, domain, options)``:

    - ``obstacles``: convex obstacles, each a :class:`Box`, a ``{"min": lo, "max": hi}`` dict,
      an (n, D) array of vertices (the obstacle is their convex hull) or a Drake ``VPolytope``;
    - ``sample``: the seed point (D,), or several seeds (k, D) that all stay inside the region
      (skein always keeps them, as Drake's ``require_sample_point_is_contained=True``); D = 3
      (x, y, z) or 4 (x, y, z, t);
    - ``domain``: a :class:`Box`, a ``(lo, hi)`` pair, an ``(A, b)`` pair or a Drake
      ``HPolyhedron``;
    - ``iteration_limit``, ``termination_threshold`` (absolute growth of the ellipsoid's volume)
      and ``relative_termination_threshold``: Drake's ``IrisOptions`` fields, with Drake's
      defaults; ``initial_radius``: the radius of the first ball around the seed (m).

    Returns a :class:`Region`. Raises ``ValueError`` for bad input and when the region cannot be
    grown (a seed outside the domain or inside an obstacle), naming the field.
    """
    seeds = np.asarray(sample, dtype=np.float64)
    seeds = _floats(seeds.reshape(1, -1) if seeds.ndim == 1 else seeds, "sample", 2)
    if seeds.shape[0] == 0:
        raise ValueError("sample: is empty: give at least one seed point")
    dim = int(seeds.shape[1])
    if dim not in (3, 4):
        raise ValueError(f"sample: points have {dim} coordinates; skein grows regions in 3-D or 4-D (x, y, z, t)")
    if isinstance(obstacles, (np.ndarray, Box)):
        raise ValueError("obstacles: expected a sequence of obstacles (a list), not one array or box")
    obs, boxes = [], []
    for k, o in enumerate(obstacles):
        v, is_box = _obstacle(o, f"obstacles[{k}]", dim)
        obs.append(v)
        boxes.append(is_box)
    a, b = _halfspaces(domain, "domain", dim)
    if a.ndim != 2 or a.shape[1] != dim or b.shape != (a.shape[0],):
        raise ValueError(f"domain: A has shape {a.shape} and b {b.shape}; expected (m, {dim}) and (m,)")
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    if b.dtype != np.float64 or not b.flags.c_contiguous:
        b = np.ascontiguousarray(b, dtype=np.float64)
    out = _native.iris(
        obs,
        seeds,
        a,
        b,
        boxes=boxes,
        iteration_limit=int(iteration_limit),
        termination_threshold=float(termination_threshold),
        relative_termination_threshold=float(relative_termination_threshold),
        initial_radius=float(initial_radius),
        remove_redundant=bool(remove_redundant),
    )
    return Region(out["A"], out["b"], out["C"], out["d"], out["volume"], out["iterations"], out["faces_raw"])


def mvie(A: ArrayLike, b: ArrayLike) -> Ellipsoid:
    """The maximum-volume ellipsoid inscribed in {x : A x ≤ b} (3-D or 4-D), by skein's barrier
    method (the polytope must be bounded with a non-empty interior)."""
    a2 = _floats(A, "A", 2)
    b1 = _floats(b, "b", 1)
    if b1.shape != (a2.shape[0],):
        raise ValueError(f"b: has {b1.size} entries, A has {a2.shape[0]} rows")
    out = _native.mvie(a2, b1)
    return Ellipsoid(out["C"], out["d"], out["volume"])


def _start(start: ArrayLike) -> np.ndarray:
    s = _floats(start, "start", np.ndim(start))
    if s.shape == (3,):
        return np.vstack([s, np.zeros(3), np.zeros(3)])
    if s.shape != (3, 3):
        raise ValueError(f"start: has shape {s.shape}; give a position (3,) or rows position, velocity, acceleration (3, 3)")
    return s


def _limits(limits: Any) -> np.ndarray:
    if isinstance(limits, Mapping):
        try:
            limits = [limits["v_max"], limits["a_max"], limits["j_max"]]
        except KeyError as e:
            raise ValueError(f"limits: missing {e.args[0]} (give v_max, a_max, j_max)") from None
    lim = _floats(limits, "limits", 1)
    if lim.shape != (3,):
        raise ValueError(f"limits: has {lim.size} entries, expected (v_max, a_max, j_max)")
    return lim


def _region_args(region: Any) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    if region is None:
        return None, None
    a, b = _halfspaces(region, "region", None)
    if a.ndim != 2 or b.shape != (a.shape[0],):
        raise ValueError(f"region: A has shape {a.shape} and b {b.shape}; expected (m, 3 or 4) and (m,)")
    return np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64)


def plan_leader(
    start: ArrayLike,
    target: ArrayLike,
    limits: Any,
    region: Any = None,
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
) -> Plan:
    """The virtual leader's MPC (the paper's Sect. 4.4): from ``start`` towards ``target`` within
    ``limits`` = (v_max, a_max, j_max) (or a dict of them), its centre inside ``region``.

    ``start`` is a position (3,) at rest or rows (position, velocity, acceleration) (3, 3);
    ``region`` is None (free space), a 3-D :class:`Region`/:class:`Box`/``(A, b)``, or a
    position-time one (4 columns) whose time axis starts ``t_offset`` s before the plan. The
    settings default to skein's (20 steps over a 2 s horizon, terminal weights q_p, q_v, q_a,
    jerk weight r). Returns a :class:`Plan`: its ``status`` (``"solved"`` or why not),
    ``check`` (continuous-time limit ratios and region violation) and ``sample(dt)``.
    """
    a, b = _region_args(region)
    return _native.plan_leader(
        _start(start), _floats(target, "target", 1), _limits(limits), a, b,
        t0=float(t0), t_offset=float(t_offset), steps=steps, horizon=horizon,
        q_p=q_p, q_v=q_v, q_a=q_a, r=r, formulation=formulation,
    )  # fmt: skip


def plan_switch(
    start: ArrayLike,
    slot: ArrayLike,
    limits: Any,
    region: Any = None,
    *,
    previous: Optional[Plan] = None,
    neighbours: Sequence[Tuple[int, Any]] = (),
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
) -> Plan:
    """One agent's collision-free switching plan to its ``slot`` (the paper's Sect. 4.3): the
    plan ends at rest, stays in ``region`` and, by linear safe corridors against each
    neighbour's previous plan, ≥ 2·radius + margin (m) from the neighbours' plans.

    ``neighbours`` is a list of (agent id, plan) where a plan is a :class:`Plan` (e.g. their
    previous switching plan) or a position (3,) at which the neighbour holds still; ``previous``
    is this agent's previous plan (default: holding still at ``start``); ``me`` is this agent's
    id (the corridor between i and j is computed with the lower id first, so both agents get
    the same plane). Other arguments as :func:`plan_leader`; the returned plan's ``separation``
    is the smallest previous-plan separation over the corridors (m).
    """
    nb = []
    for k, item in enumerate(neighbours):
        try:
            ident, plan = item
        except (TypeError, ValueError):
            raise ValueError(f"neighbours[{k}]: expected (agent id, plan or position)") from None
        if not isinstance(plan, Plan):
            plan = Plan.hold(float(t0), _floats(plan, f"neighbours[{k}]", 1))
        if not isinstance(ident, (int, np.integer)) or not 0 <= int(ident) < 2**32:
            raise ValueError(f"neighbours[{k}]: the id must be an integer in [0, 2^32), got {ident!r}")
        nb.append((int(ident), plan))
    if not isinstance(me, (int, np.integer)) or not 0 <= int(me) < 2**32:
        raise ValueError(f"me: must be an integer in [0, 2^32), got {me!r}")
    a, b = _region_args(region)
    return _native.plan_switch(
        _start(start), _floats(slot, "slot", 1), _limits(limits), a, b,
        previous=previous, neighbours=nb, me=int(me), radius=float(radius), margin=float(margin),
        t0=float(t0), t_offset=float(t_offset), steps=steps, horizon=horizon, q_p=q_p, q_v=q_v,
        q_a=q_a, r=r, running_position=running_position, formulation=formulation,
    )  # fmt: skip


STATE_COLUMNS = ("px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz")


class Run:
    """A run: ``summary`` (summary.json as a dict), ``trajectory`` (trajectory.csv as a NumPy
    structured array with fields t, agent, mode, px … jz; agent 0 is the virtual leader),
    ``events`` (events.jsonl as a list of dicts), ``scenario`` (the TOML text), ``folder`` (the
    run folder, or None for a run kept in memory) and ``version`` (skein's, that wrote it)."""

    def __init__(self, raw: Dict[str, Any]) -> None:
        self.summary: Dict[str, Any] = json.loads(raw["summary_json"])
        self.events: List[Dict[str, Any]] = [json.loads(line) for line in raw["events_jsonl"].splitlines() if line]
        self.scenario: str = raw["scenario_toml"]
        self.folder: Optional[Path] = Path(raw["folder"]) if raw["folder"] is not None else None
        self.version: str = raw["version"]
        cols = raw["trajectory"]
        modes = np.array(raw["modes"])
        width = max(len(m) for m in raw["modes"])
        dtype = [("t", "f8"), ("agent", "u4"), ("mode", f"U{width}")] + [(c, "f8") for c in STATE_COLUMNS]
        tr = np.empty(len(cols["t"]), dtype=dtype)
        tr["t"] = cols["t"]
        tr["agent"] = cols["agent"]
        tr["mode"] = modes[cols["mode"]]
        for c in STATE_COLUMNS:
            tr[c] = cols[c]
        self.trajectory: np.ndarray = tr

    @property
    def success(self) -> bool:
        """Whether the team reached every target (every live follower at its slot or goal)."""
        return bool(self.summary.get("success", False))

    def agent(self, agent: int) -> np.ndarray:
        """The trajectory rows of one agent (0 = the virtual leader)."""
        return self.trajectory[self.trajectory["agent"] == agent]

    def positions(self, agent: int) -> np.ndarray:
        """(n, 3) positions of one agent, m."""
        rows = self.agent(agent)
        return np.column_stack([rows["px"], rows["py"], rows["pz"]])

    def to_pandas(self):  # -> pandas.DataFrame
        """The trajectory as a pandas DataFrame (mode as a categorical); needs pandas."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("Run.to_pandas needs pandas: pip install pandas") from None
        df = pd.DataFrame({name: self.trajectory[name] for name in self.trajectory.dtype.names})
        df["mode"] = df["mode"].astype("category")
        return df

    def __repr__(self) -> str:
        s = self.summary
        where = f", folder={str(self.folder)!r}" if self.folder else ""
        return (
            f"Run({s.get('scenario')!r}, success={self.success}, targets={s.get('targets_reached')}/"
            f"{s.get('targets_total')}, rows={len(self.trajectory)}{where})"
        )


def _scenario_source(scenario: Union[str, os.PathLike, Mapping[str, Any]]) -> Tuple[str, str, bool]:
    if isinstance(scenario, Mapping):
        try:
            return json.dumps(scenario, allow_nan=False), "<dict>", True
        except (TypeError, ValueError) as e:
            raise ScenarioError(f"<dict>: {e}") from None
    path = os.fspath(scenario)
    try:
        with open(path, encoding="utf-8") as f:
            return f.read(), path, False
    except OSError as e:
        raise OSError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text ({e.reason})") from None


def run(
    scenario: Union[str, os.PathLike, Mapping[str, Any]],
    out: Optional[Union[str, os.PathLike]] = None,
    *,
    reproducible: bool = False,
) -> Run:
    """Runs a scenario: a path to a scenario TOML file (docs/scenario-format.md) or the same
    table as a dict (e.g. from :func:`read_scenario`, changed). With ``out`` the complete run
    folder is written there as by ``skein run --out`` (an existing folder is replaced only if
    skein wrote it); without, the run is kept in memory. ``reproducible`` leaves the wall-clock
    and CPU-time numbers out of the summary, as ``skein run --reproducible``.
    """
    text, name, is_json = _scenario_source(scenario)
    raw = _native.run(text, name, json=is_json, out=None if out is None else os.fspath(out), reproducible=reproducible)
    return Run(raw)


def load(run_dir: Union[str, os.PathLike]) -> Run:
    """Reads a run folder written by ``skein run`` (or :func:`run` with ``out``)."""
    return Run(_native.load(os.fspath(run_dir)))


def read_scenario(path: Union[str, os.PathLike]) -> Dict[str, Any]:
    """A scenario file, validated, as a dict (change it and pass it to :func:`run`)."""
    return json.loads(_native.scenario_json(os.fspath(path)))
