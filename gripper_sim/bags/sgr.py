"""The successful grasp range from recorded trial bags (one bag per trial, `split:=trial`).

Each bag is read with rosbags (`AnyReader`, Jazzy typestore). Its trial is the recorder's
`custom_data` `gripper_sim.trial_id` (else the bag's first /trial_id); the trial's
/grasp/outcome (diagnostic_msgs/DiagnosticStatus of grasp_controller, found in the
trial's bag or, when the middleware delivered it late, in a later one) gives the start,
the outcome, the reason, the final pose and the time; its /trial/status (sim_node), when
recorded, gives the inputs the trial ran with, which must equal the inputs used here
(apart from the start). `sgr_from_bags` checks that the starts are distinct cell centres
of the grid and cover every start that clears the hand, then builds the `SGRResult` with
`sgr_from_outcomes`. No rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.sgr import SGRResult, grid_starts, sgr_from_outcomes
from ..core import layout as L
from ..errors import InputError
from ..model.engine import REASONS
from ..model.params import BODY_NAMES, GraspInputs
from ..protocol.parameters import STRING_FIELDS
from .manifest import MANIFEST_NAME, read_manifest, sweep_starts

__all__ = [
    "OUTCOME_TOPIC",
    "STATUS_TOPIC",
    "TrialOutcome",
    "BagRecords",
    "BagSelection",
    "read_bag_records",
    "read_trial_outcomes",
    "select_bags",
    "sgr_from_bags",
    "sgr_from_trials",
]

OUTCOME_TOPIC = "/grasp/outcome"
STATUS_TOPIC = "/trial/status"
TRIAL_TOPIC = "/trial_id"
_STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
#: The topics read here and their message types.
_TOPIC_TYPES = {
    OUTCOME_TOPIC: _STATUS_TYPE,
    STATUS_TOPIC: _STATUS_TYPE,
    TRIAL_TOPIC: "std_msgs/msg/UInt32",
}
#: A start matches a cell centre if it is this close to it, in units of the grid step.
ON_GRID_TOL = 1e-6
_REASON_CODES = {text: code for code, text in REASONS.items()}
_FIELDS = tuple(f.name for f in dataclasses.fields(GraspInputs))


@dataclass(frozen=True)
class TrialOutcome:
    """What one trial bag says about its grasp (SI units)."""

    bag: Path | None  # the trial's own bag (None: not among the bags given)
    recorded_in: Path  # the bag that holds its /grasp/outcome (usually `bag`)
    trial_id: int
    x: float  # m, start
    y: float
    outcome: str
    reason: str
    termination: str
    final: tuple[float, float, float]  # x, y (m), theta (rad)
    time: float  # s of sim time
    steps: int
    contacts: tuple[str, ...]
    inputs: GraspInputs | None  # the trial's inputs from /trial/status, if recorded

    @property
    def source(self) -> Path:
        """The bag to name in a message about this trial."""
        return self.bag or self.recorded_in


def _values(msg: Any) -> dict[str, str]:
    return {str(kv.key): str(kv.value) for kv in msg.values}


def _inputs_of(values: dict[str, str]) -> GraspInputs | None:
    """GraspInputs from sim_node's `input.<field>` key-values (None if absent or bad)."""
    data: dict[str, Any] = {}
    for name in _FIELDS:
        text = values.get("input." + name)
        if text is None:
            return None
        if name in STRING_FIELDS:
            data[name] = text
        elif text == "":
            data[name] = None
        else:
            try:
                data[name] = float(text)
            except ValueError:
                return None
    try:
        return GraspInputs.from_mapping(data, units="si")
    except InputError:
        return None


def _bad(bag: Path, why: str) -> InputError:
    return InputError("bag", str(bag), why)


@dataclass(frozen=True)
class BagRecords:
    """What one trial bag holds of the trials: its own trial id and the key-values of
    every /grasp/outcome and /trial/status message in it (of any trial)."""

    bag: Path
    trial_id: int | None
    outcomes: tuple[dict[str, str], ...]
    statuses: tuple[dict[str, str], ...]


def read_bag_records(bag: str | Path) -> BagRecords:
    """The trial id, outcomes and statuses of one bag (InputError if it cannot be read)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from .read_errors import BAG_READ_ERRORS, error_text

    path = Path(bag)
    if not path.is_dir():
        raise _bad(path, "is not a bag directory")
    if not (path / "metadata.yaml").is_file():
        hint = "; recover it with `gripper-sim bag-recover`" if any(path.glob("*.mcap")) else ""
        raise _bad(path, f"has no metadata.yaml (not a closed rosbag2 bag){hint}")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except BAG_READ_ERRORS as exc:
        raise _bad(path, f"cannot be read: {error_text(exc)}") from None
    trial: int | None = None
    outcomes: list[dict[str, str]] = []
    statuses: list[dict[str, str]] = []
    try:
        meta: Any = getattr(reader.readers[0], "metadata", None)
        custom = getattr(meta, "custom", None) or {}
        if str(custom.get("gripper_sim.trial_id", "")).isdigit():
            trial = int(custom["gripper_sim.trial_id"])
        wanted = [c for c in reader.connections if c.topic in _TOPIC_TYPES]
        for c in wanted:
            if c.msgtype != _TOPIC_TYPES[c.topic]:
                raise _bad(path, f"its {c.topic} is a {c.msgtype}, not a {_TOPIC_TYPES[c.topic]}")
        # (rosbags reads every connection for an empty filter)
        for conn, _, raw in reader.messages(connections=wanted) if wanted else ():
            msg: Any = reader.deserialize(raw, conn.msgtype)
            if conn.topic == TRIAL_TOPIC:
                if trial is None:
                    trial = int(msg.data)
            else:
                (outcomes if conn.topic == OUTCOME_TOPIC else statuses).append(_values(msg))
    except InputError:  # (an InputError is a ValueError too)
        raise
    except BAG_READ_ERRORS as exc:  # a damaged record (rosbags raises its parsers' errors)
        raise _bad(path, f"is damaged: a record cannot be read ({error_text(exc)})") from None
    finally:
        reader.close()
    ids = {v.get("trial_id", "") for v in outcomes}
    if trial is None and len(ids) == 1 and ids.pop().isdigit():
        trial = int(outcomes[0]["trial_id"])  # a bag of one trial, without /trial_id
    return BagRecords(path, trial, tuple(outcomes), tuple(statuses))


def read_trial_outcomes(bags: Sequence[str | Path]) -> list[TrialOutcome]:
    """The outcome of every trial the bags hold: each bag's own trial, in the order of
    `bags`, then the trials whose outcome is in a bag given but whose own bag is not.

    An outcome is looked for in every bag given, not only in its trial's: the recorder
    files a message by its publish time but closes a trial's bag 1 s after the next trial
    starts, so an outcome the middleware delivered late (a reliable repair under load can
    take seconds) is in a later trial's bag, and a trial whose /trial_id the recorder never
    received has no bag of its own. InputError naming the bag if no bag holds the outcome
    of its trial.
    """
    records = [read_bag_records(b) for b in bags]
    outcomes: dict[str, list[tuple[dict[str, str], Path]]] = {}
    statuses: dict[str, list[dict[str, str]]] = {}
    for r in records:
        for v in r.outcomes:
            outcomes.setdefault(v.get("trial_id", ""), []).append((v, r.bag))
        for v in r.statuses:
            statuses.setdefault(v.get("trial_id", ""), []).append(v)
    for r in records:
        if r.trial_id is None:
            raise _bad(
                r.bag, f"has no {TRIAL_TOPIC} and no single {OUTCOME_TOPIC}: not a trial bag"
            )
    own = {str(r.trial_id): r.bag for r in records}
    out = [_outcome_of(str(r.trial_id), r.bag, outcomes, statuses) for r in records]
    others = sorted((k for k in outcomes if k not in own), key=lambda k: (len(k), k))
    return out + [_outcome_of(k, None, outcomes, statuses) for k in others]


def _outcome_of(
    trial: str,
    bag: Path | None,
    outcomes: dict[str, list[tuple[dict[str, str], Path]]],
    statuses: dict[str, list[dict[str, str]]],
) -> TrialOutcome:
    found = outcomes.get(trial, [])
    if not found:
        assert bag is not None
        raise _bad(
            bag,
            f"has no {OUTCOME_TOPIC} of its trial {trial}, nor has any other bag given (the "
            "trial was not run to its end, or its outcome was not recorded)",
        )
    v, recorded_in = found[0]
    path = bag or recorded_in
    if len({tuple(sorted(v.items())) for v, _ in found}) > 1:
        where = ", ".join(sorted({str(b) for _, b in found}))
        raise _bad(path, f"{len(found)} different {OUTCOME_TOPIC} of trial {trial} in {where}")
    if v.get("termination") == "reset":
        raise _bad(path, f"trial {trial} was reset before its grasp ended: no outcome")
    try:
        trial_id = int(trial)
        start = (float(v["start_x"]), float(v["start_y"]))
        final = (float(v["final_x"]), float(v["final_y"]), float(v["final_theta"]))
        t, steps = float(v["time"]), int(v["steps"])
        outcome, reason, termination = v["outcome"], v["reason"], v["termination"]
        contacts = tuple(c for c in v.get("contacts", "").split(",") if c)
    except (KeyError, ValueError) as exc:
        raise _bad(path, f"its {OUTCOME_TOPIC} of trial {trial} is malformed ({exc})") from None
    if not all(map(math.isfinite, start)):
        raise _bad(path, f"its {OUTCOME_TOPIC} of trial {trial} has no start position")
    own_status = statuses.get(trial, [])
    inputs = _inputs_of(own_status[-1]) if own_status else None
    return TrialOutcome(
        bag=bag,
        recorded_in=recorded_in,
        trial_id=trial_id,
        x=start[0],
        y=start[1],
        outcome=outcome,
        reason=reason,
        termination=termination,
        final=final,
        time=t,
        steps=steps,
        contacts=contacts,
        inputs=inputs,
    )


# --------------------------------------------------------------------------- finding bags
@dataclass(frozen=True)
class BagSelection:
    """The bags named on the command line and the ros-sweep manifest found beside them."""

    bags: tuple[Path, ...]
    manifest: dict[str, Any] | None
    manifest_path: Path | None
    skipped: tuple[Path, ...]  # the manifest's idle bags (trials without a grasp)


def _is_bag(path: Path) -> bool:
    return path.is_dir() and ((path / "metadata.yaml").is_file() or any(path.glob("*.mcap")))


def select_bags(paths: Iterable[str | Path]) -> BagSelection:
    """Trial bags from `paths`: bag directories, or directories holding bags (a ros-sweep
    output: its manifest's idle bags are left out). The manifest is `manifest.json` in such
    a directory or beside a bag; several must agree on the inputs and the grid step."""
    bags: list[Path] = []
    skipped: list[Path] = []
    manifests: dict[Path, dict[str, Any]] = {}

    def manifest_in(directory: Path) -> dict[str, Any] | None:
        p = (directory / MANIFEST_NAME).resolve()
        if p not in manifests and p.is_file():
            manifests[p] = read_manifest(p)
        return manifests.get(p)

    for item in paths:
        p = Path(item)
        if not p.exists():
            raise InputError("BAG", str(p), "no such file or directory")
        if _is_bag(p):
            bags.append(p)
            manifest_in(p.parent)
        elif p.is_dir():
            found = sorted(d for d in p.iterdir() if _is_bag(d))
            if not found:
                raise InputError("BAG", str(p), "is neither a bag nor a directory holding bags")
            doc = manifest_in(p)
            idle = set(doc.get("idle_bags", [])) if doc else set()
            bags += [d for d in found if d.name not in idle]
            skipped += [d for d in found if d.name in idle]
        else:
            raise InputError("BAG", str(p), "is not a bag directory")
    unique = list(dict.fromkeys(b.resolve() for b in bags))
    by_resolved = {b.resolve(): b for b in bags}
    if not unique:
        raise InputError("BAG", " ".join(map(str, paths)), "holds no trial bags")
    docs = list(manifests.items())
    for path, doc in docs[1:]:
        first_path, first = docs[0]
        for key in ("inputs", "grid_step"):
            if doc.get(key) != first.get(key):
                raise InputError(
                    "manifest", str(path), f"its {key} differ from those of {first_path}"
                )
    return BagSelection(
        bags=tuple(by_resolved[b] for b in unique),
        manifest=docs[0][1] if docs else None,
        manifest_path=docs[0][0] if docs else None,
        skipped=tuple(skipped),
    )


# --------------------------------------------------------------------------- the SGR
def _contact_mask(names: Sequence[str]) -> int:
    return sum(1 << BODY_NAMES.index(n) for n in names if n in BODY_NAMES)


def sgr_from_bags(bags: Sequence[str | Path], inputs: GraspInputs, step: float | None) -> SGRResult:
    """The SGR of `inputs` on the grid of `step` (default 0.0125 S) from one trial bag per
    start that clears the hand (InputError naming the bag or the start otherwise)."""
    return sgr_from_trials(read_trial_outcomes(bags), inputs, step, n_bags=len(bags))


def sgr_from_trials(
    trials: Sequence[TrialOutcome],
    inputs: GraspInputs,
    step: float | None,
    *,
    n_bags: int | None = None,
) -> SGRResult:
    """`sgr_from_bags` on outcomes already read: checks the inputs, the grid and its
    coverage, then `sgr_from_outcomes` (reasons, final poses and contacts filled in)."""
    grid = grid_starts(inputs, step)
    d = grid.step
    index = {
        (round(a / d * 2), round(b / d * 2)): k
        for k, (a, b) in enumerate(zip(grid.x.tolist(), grid.y.tolist(), strict=True))
    }
    cell: dict[int, TrialOutcome] = {}
    for t in trials:
        if t.inputs is not None:
            expected = inputs.replace(x_i=t.x, y_i=t.y)
            diff = [n for n in _FIELDS if getattr(t.inputs, n) != getattr(expected, n)]
            if diff:
                n = diff[0]
                raise _bad(
                    t.source,
                    f"was recorded with {n} = {getattr(t.inputs, n)!r}, not "
                    f"{getattr(expected, n)!r}: give the inputs of the sweep (its manifest "
                    "or the same flags)",
                )
        k = index.get((round(t.x / d * 2), round(t.y / d * 2)))
        if k is None or max(abs(t.x - grid.x[k]), abs(t.y - grid.y[k])) > ON_GRID_TOL * d:
            raise _bad(
                t.source,
                f"its start ({t.x:.6g}, {t.y:.6g}) m is not a cell centre of the grid of step "
                f"{d:.6g} m (another --grid-step or other inputs?)",
            )
        if k in cell:
            raise InputError(
                "bags",
                f"{cell[k].source} and {t.source}",
                f"both hold the start ({t.x:.6g}, {t.y:.6g}) m: give each start once",
            )
        cell[k] = t
    runnable = sweep_starts(inputs, step)
    keys = {
        index[(round(a / d * 2), round(b / d * 2))]
        for a, b in zip(runnable.x, runnable.y, strict=True)
    }
    missing = sorted(keys - cell.keys())
    if missing:
        k = missing[0]
        raise InputError(
            "bags",
            f"{len(trials)} bags",
            f"the grid is incomplete: {len(missing)} of the {runnable.n} starts clear of the "
            f"hand have no bag, e.g. ({grid.x[k]:.6g}, {grid.y[k]:.6g}) m",
        )
    extra = [k for k in cell if k not in keys]
    if extra:
        t = cell[extra[0]]
        raise _bad(
            t.source, f"its start ({t.x:.6g}, {t.y:.6g}) m overlaps the hand (other inputs?)"
        )

    result = sgr_from_outcomes(
        inputs,
        d,
        [t.x for t in trials],
        [t.y for t in trials],
        [t.outcome for t in trials],
        [t.time for t in trials],
    )
    reason = np.full(grid.n, L.REASON_INTERFERING, dtype=np.int64)
    final = np.column_stack([grid.x, grid.y, np.zeros(grid.n)])
    contact = np.zeros(grid.n, dtype=np.int64)
    for k, t in cell.items():
        reason[k] = _REASON_CODES.get(t.reason, L.REASON_NONE)
        final[k] = t.final
        contact[k] = _contact_mask(t.contacts)
    return dataclasses.replace(
        result,
        reason=reason,
        final=final,
        contact=contact,
        steps=sum(t.steps for t in trials),
        extra={
            "n_bags": n_bags if n_bags is not None else len({t.source for t in trials}),
            "n_trials": len(trials),
            "source": "bags",
            "outcomes_in_other_bags": sum(t.recorded_in != t.bag for t in trials),
            "trials_without_own_bag": sum(t.bag is None for t in trials),
        },
    )
