"""Parameter sweeps of the successful grasp range: cross products, resumable, scale-out.

A sweep varies one or more *sweepable quantities* over lists or ranges and computes the
SGR (Eqs. 20-21) at every point of their cross product. A quantity is

* any `GraspInputs` field (SI inside; `to_si` converts paper units at the edge),
* an alias: `omega` (all four joint speeds), `E` (E_1 = E_2 = P_O), `T` (T_A..T_D),
* a normalised quantity of section 5 (see `DERIVED`), which keeps the other normalised
  ratios of the hand fixed: e.g. `L_r` re-splits the finger length (S - P) / 2 between
  L_L and L_U at the same span S and palm P.

Derived quantities are applied after the absolute ones, in the order of `DERIVED`
(S first: it rescales the whole hand, then the others act on the rescaled hand).

Every point is keyed by a hash of its full input set, its grid step and the model source
(`model_hash`), and stored as one JSON line in `<dir>/points.jsonl` as soon as it is
finished; `run_sweep` reuses every stored point whose key matches, so an interrupted sweep
resumes without recomputing and a changed base or grid step never reuses stale points.
Points run one after another on all local cores (`LocalEvaluator`, compute_sgr is already
parallel) or as one task each on a Dask distributed cluster (`DaskEvaluator`).
"""

from .evaluators import (
    SCHEDULER_ENV,
    ComputeFn,
    DaskEvaluator,
    Evaluator,
    LocalEvaluator,
    compute_point,
    evaluator_for,
)
from .outputs import write_outputs
from .quantities import (
    ALIASES,
    DERIVED,
    Axis,
    Quantity,
    Value,
    display_unit,
    from_si,
    nice,
    parse_axis,
    parse_values,
    quantity,
    sweepable_names,
    to_si,
)
from .runner import (
    DirectoryLock,
    SweepResult,
    SweepStart,
    run_sweep,
    stale_count,
    write_json_atomic,
)
from .spec import SweepPoint, SweepSpec, apply_values, check_axes, make_point, model_hash, point_key
from .store import INDEX_FILE, POINTS_FILE, PointResult, PointStore

__all__ = [
    "Value",
    "Quantity",
    "DERIVED",
    "ALIASES",
    "SCHEDULER_ENV",
    "POINTS_FILE",
    "INDEX_FILE",
    "quantity",
    "sweepable_names",
    "parse_values",
    "to_si",
    "from_si",
    "display_unit",
    "nice",
    "Axis",
    "parse_axis",
    "SweepSpec",
    "SweepPoint",
    "make_point",
    "apply_values",
    "check_axes",
    "stale_count",
    "model_hash",
    "point_key",
    "PointResult",
    "PointStore",
    "DirectoryLock",
    "write_json_atomic",
    "Evaluator",
    "ComputeFn",
    "compute_point",
    "LocalEvaluator",
    "DaskEvaluator",
    "evaluator_for",
    "SweepStart",
    "SweepResult",
    "run_sweep",
    "write_outputs",
]
