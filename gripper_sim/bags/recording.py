"""sim_node's own bags (parameter `record_output`): every message it publishes, written in-process.

The recorder node takes messages from the middleware, so in lockstep, where the simulator
runs as fast as the controller answers, a recorder that falls behind by more than the
writers' history (1000 messages) loses some. Writing in the simulator's process has no
such limit: each message goes into the bag synchronously, in publication order, with its
sim time as log time, at about 3 us a message (docs/PERFORMANCE.md). What is written:
the simulator's topics and /tf exactly as the live view serves them
(`live_messages.tick_messages`), /trial_id, /trial/status, the scene markers, and what
the simulator receives from the controller (/joint_commands, /grasp/phase,
/grasp/outcome). /diagnostics (wall-clock statistics) is left to the recorder node.

Latched state that outlasts a trial (`once`: sim_node's /robot_description and
/tf_static) is handed over again at every trial start and written into a bag only when it
differs from what that bag holds of the topic: once per change in a session's bag, and at
the start of every trial's bag, as a late transient-local subscriber would get it.

With `split` = trial, a /trial_id opens the next trial's bag; a trial's bag stays open
for the controller's late messages of it (its /grasp/outcome, /grasp/phase by their trial
ids, /joint_commands by stamp) until its outcome is written into it, however many trials
begin meanwhile, and is closed then: never on a clock. Bags without an outcome (a trial
reset before its grasp ended) are closed with the recording.

A killed sim_node loses at most about 0.5 s of its bags: bags/writer.py closes a chunk at
1 MiB or 0.5 s, checked on every write and, while the sim is idle, by a flusher thread
every 0.1 s (a lock keeps it and the sim's writes apart).
"""

from __future__ import annotations

import struct
import threading
from collections.abc import Iterable
from datetime import datetime
from pathlib import Path

from rosbags.interfaces import Qos

from ..errors import BagError, InputError
from ..protocol import messages as m
from .writer import BagExistsError, BagFile, typestore

__all__ = ["SimRecording", "SPLIT_MODES", "default_bag_name", "trial_bag_path"]

SPLIT_MODES = ("session", "trial")
STATUS_TYPE = "diagnostic_msgs/msg/DiagnosticStatus"
#: Controller topics filed by the trial id in one of their key-values.
TRIAL_KEYS = {m.GRASP_OUTCOME: "trial_id", m.GRASP_PHASE: "sim_trial_id"}


def default_bag_name() -> str:
    return datetime.now().strftime("grasp_%Y%m%d_%H%M%S")


def trial_bag_path(output: Path, bag_name: str, trial: int) -> Path:
    """The bag of `trial` (the recorder's naming: <bag_name>_trial<NNNN>)."""
    return output / f"{bag_name}_trial{trial:04d}"


class _Open:
    """A trial's open bag and the stamp of the trial's first state."""

    def __init__(self, trial: int | None, start_ns: int, bag: BagFile) -> None:
        self.trial = trial
        self.start_ns = start_ns
        self.bag = bag
        self.outcome = False
        self.held: dict[str, bytes] = {}  # topic in `once`: the message written last


class SimRecording:
    """Bags of one sim_node run (see the module docstring); a live-view-like sink."""

    watched = True  # the sim builds the per-tick messages for every sink that watches

    def __init__(
        self,
        output: Path,
        bag_name: str,
        split: str,
        qos: dict[str, Qos] | None = None,
        once: Iterable[str] = (),
    ) -> None:
        if split not in SPLIT_MODES:
            raise InputError("record_split", split, "must be 'session' or 'trial'")
        if not bag_name or "/" in bag_name or bag_name in (".", ".."):
            raise InputError("record_bag_name", bag_name, "must be a plain directory name")
        self.output = Path(output)
        self.bag_name = bag_name
        self.split = split
        self._qos = qos or {}
        self._once = frozenset(once)
        self.written: list[tuple[Path, dict[str, int]]] = []
        self._errors: list[str] = []
        self._current: _Open | None = None
        self._waiting: dict[int, _Open] = {}  # earlier trials whose outcome is not in yet
        self._lock = threading.Lock()
        self._stop = threading.Event()
        if split == "session":
            self._current = _Open(None, 0, self._open(self.output / bag_name, None))
        else:
            taken = sorted(self.output.glob(f"{bag_name}_trial*")) if self.output.is_dir() else []
            if taken:
                raise InputError(
                    "record_bag_name",
                    bag_name,
                    f"{taken[0]} exists already (bags are never overwritten): choose another "
                    "name or output directory",
                )
        self._flusher = threading.Thread(target=self._flush_loop, name="bag-flush", daemon=True)
        self._flusher.start()

    def _flush_loop(self) -> None:
        """Hand due chunks to the OS while the sim is idle (bags/writer.py)."""
        while not self._stop.wait(0.1):
            with self._lock:
                for opened in self._opened():
                    if not opened.bag.closed:
                        opened.bag.flush_due()

    def _opened(self) -> list[_Open]:
        return [o for o in (*self._waiting.values(), self._current) if o is not None]

    def _open(self, path: Path, trial: int | None) -> BagFile:
        custom = {"gripper_sim.split": self.split, "gripper_sim.writer": "sim_node"}
        if trial is not None:
            custom["gripper_sim.trial_id"] = str(trial)
        try:
            return BagFile(path, custom)
        except BagExistsError as exc:
            raise InputError("record_output", str(self.output), str(exc)) from None

    # ------------------------------------------------------------------ sink
    def log(self, topic: str, typename: str, data: bytes, log_ns: int) -> bool:
        """Write one message (CDR `data`, sim time `log_ns`) into the bag it belongs to;
        False if it was not written (trial mode before the first /trial_id, or a `once`
        topic's message that bag holds already)."""
        with self._lock:
            return self._log(topic, typename, data, log_ns)

    def _log(self, topic: str, typename: str, data: bytes, log_ns: int) -> bool:
        if topic == m.TRIAL_ID and self.split == "trial":
            self._new_trial(struct.unpack_from("<I", data, 4)[0], log_ns)
        target = self._target(topic, data)
        if target is None:  # trial mode before the first /trial_id: nothing to file into
            return False
        if topic in self._once:
            if target.held.get(topic) == data:
                return False
            target.held[topic] = data
        bag = target.bag
        if topic not in bag.conns:
            qos = self._qos.get(topic)
            bag.add(topic, typename, [qos] if qos is not None else None)
        bag.write(topic, log_ns, data)
        if topic == m.GRASP_OUTCOME:
            target.outcome = True
            if target is not self._current and target.trial is not None:
                self._waiting.pop(target.trial, None)
                self._close(target)
        return True

    def _new_trial(self, trial: int, start_ns: int) -> None:
        previous = self._current
        if previous is not None and previous.trial is not None:
            if previous.outcome:
                self._close(previous)
            else:
                self._waiting[previous.trial] = previous  # its outcome may still come
        path = trial_bag_path(self.output, self.bag_name, trial)
        self._current = _Open(trial, start_ns, self._open(path, trial))

    def _target(self, topic: str, data: bytes) -> _Open | None:
        """The open bag of the message's trial: by trial id (controller topics), by stamp
        (/joint_commands), else the current trial's."""
        current = self._current
        if self._waiting:
            key = TRIAL_KEYS.get(topic)
            if key is not None:
                trial = _trial_of(data, key)
                if trial is not None and trial in self._waiting:
                    return self._waiting[trial]
            elif topic == m.JOINT_COMMANDS and current is not None:
                (sec, nanosec) = struct.unpack_from("<iI", data, 4)
                stamp = sec * 1_000_000_000 + nanosec
                if stamp < current.start_ns:
                    earlier = [o for o in self._waiting.values() if o.start_ns <= stamp]
                    if earlier:
                        return max(earlier, key=lambda o: o.start_ns)
        return current

    # ------------------------------------------------------------------ end
    def _close(self, opened: _Open) -> None:
        bag = opened.bag
        if bag.closed:
            return
        try:
            bag.close()
        except BagError as exc:
            self._errors.append(str(exc))
            return
        self.written.append((bag.path, dict(bag.counts)))

    def close(self) -> list[tuple[Path, dict[str, int]]]:
        """Close every open bag (metadata.yaml written); (path, counts) of each bag;
        BagError naming every bag that could not be closed."""
        self._stop.set()
        self._flusher.join()
        with self._lock:
            for opened in self._opened():
                self._close(opened)
            self._waiting.clear()
            self._current = None
        if self._errors:
            raise BagError("; ".join(self._errors))
        return sorted(self.written)


def _trial_of(data: bytes, key: str) -> int | None:
    """The integer key-value `key` of a DiagnosticStatus in CDR, or None."""
    msg = typestore().deserialize_cdr(data, STATUS_TYPE)
    for kv in msg.values:
        if kv.key == key:
            try:
                return int(kv.value)
            except ValueError:
                return None
    return None
