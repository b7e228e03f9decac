"""What a recording lost, per topic, and how that is said: ROS-free.

Three witnesses, each counted per topic (`LossCounter`):

- gaps in sim-time stamps of the topics the simulator publishes at every tick
  (GAP_TOPICS), once the tick period is known (`input.dt` of a /trial/status; a
  republished state, same stamp, is no gap);
- gaps in the publication sequence numbers of a topic with one writer, and the
  middleware's own message-lost events (the recorder's subscription event callback),
  counted apart since both can see the same loss;
- the simulator's `published:<topic>` counts in /trial/status (`published_counts`): what
  it published on each topic in the current trial so far; its last status of a trial is
  final. Absent in bags of older simulators: then only the two others count.

`LossCounter.report()` is what the recorder logs at WARN when a loss is new, publishes on
/diagnostics and writes into the bag (`STATUS_TOPIC` and metadata custom_data
`gripper_sim.lost`), so that a bag never looks complete when it is not.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..protocol import messages as m
from ..protocol.status import PUBLISHED_PREFIX, published_counts

__all__ = [
    "PUBLISHED_PREFIX",
    "GAP_TOPICS",
    "STATUS_TOPIC",
    "STATUS_NAME",
    "published_counts",
    "TopicLoss",
    "LossCounter",
]

#: Key prefix of the simulator's per-topic counts in /trial/status.
#: Topics the simulator publishes at every tick, stamped with its sim time.
GAP_TOPICS = frozenset({m.JOINT_STATES})
#: The recorder's own status topic, in every bag it writes (diagnostic_msgs/DiagnosticStatus).
STATUS_TOPIC = "/recorder/status"
STATUS_NAME = "gripper_sim recorder"


@dataclass(frozen=True)
class TopicLoss:
    """What is known of one topic: recorded, lost by stamp gaps, lost by the middleware's
    count, and what the simulator says it published (None: not said)."""

    topic: str
    recorded: int
    gaps: int
    seq: int
    dds: int
    published: int | None

    @property
    def lost(self) -> int:
        """The largest count any witness gives (the published count only once final)."""
        missing = self.published - self.recorded if self.published is not None else 0
        return max(self.gaps, self.seq, self.dds, missing, 0)


@dataclass
class _Topic:
    recorded: int = 0
    gaps: int = 0
    seq: int = 0
    dds: int = 0
    last_stamp_ns: int | None = None


@dataclass
class LossCounter:
    """Counts of one bag (or one session) per topic; see the module docstring.

    `trial`: the trial a trial bag is of (only that trial's statuses count), None for a
    session (the published counts of every trial add up). Published counts are compared
    with what was recorded only when asked for the final figures (`final=True`, at the
    bag's close): during a trial a status can be taken before messages it counts."""

    trial: int | None = None
    topics: dict[str, _Topic] = field(default_factory=dict)
    period_ns: int | None = None  # the tick period, from a /trial/status's input.dt
    published: dict[str, dict[str, int]] = field(default_factory=dict)  # trial -> counts
    reported: dict[str, int] = field(default_factory=dict)  # losses already said
    dirty: bool = False  # a gap or a middleware loss since the last new_losses()

    def _of(self, topic: str) -> _Topic:
        known = self.topics.get(topic)
        if known is None:
            known = self.topics[topic] = _Topic()
        return known

    def took(self, topic: str, stamp_ns: int | None) -> None:
        """One message of `topic` recorded (its sim-time stamp, if it has one)."""
        t = self._of(topic)
        t.recorded += 1
        if topic not in GAP_TOPICS or stamp_ns is None:
            return
        last, t.last_stamp_ns = t.last_stamp_ns, stamp_ns
        period = self.period_ns
        if last is None or period is None or stamp_ns <= last:
            return  # the first, a republished state or a new sim (time went back)
        missed = round((stamp_ns - last) / period) - 1
        if missed > 0:
            t.gaps += missed
            self.dirty = True

    def lost_by_sequence(self, topic: str, count: int) -> None:
        """`count` more publication sequence numbers of `topic`'s one writer were skipped."""
        if count > 0:
            self._of(topic).seq += int(count)
            self.dirty = True

    def lost_by_middleware(self, topic: str, count: int) -> None:
        """The middleware reported `count` more messages of `topic` lost (its message-lost
        event; it may see the same loss as the sequence numbers: the largest counts)."""
        if count > 0:
            self._of(topic).dds += int(count)
            self.dirty = True

    def status(self, values: Mapping[str, str]) -> None:
        """A /trial/status: its tick period and published counts (a later status of a
        trial replaces an earlier one's; a trial bag ignores other trials' statuses)."""
        trial = values.get("trial_id", "")
        if self.trial is not None and trial != str(self.trial):
            return
        try:
            dt = float(values.get("input.dt", ""))
        except ValueError:
            dt = 0.0
        if dt > 0:
            self.period_ns = round(dt * 1e9)
        counts = published_counts(values)
        if counts:
            self.published[trial] = counts
            for topic in counts:
                self._of(topic)

    def _published(self, topic: str) -> int | None:
        counts = [c[topic] for c in self.published.values() if topic in c]
        return sum(counts) if counts else None

    def report(self, *, final: bool = False) -> list[TopicLoss]:
        """Every topic seen, by name (`final`: with the simulator's published counts)."""
        return [
            TopicLoss(
                name, t.recorded, t.gaps, t.seq, t.dds, self._published(name) if final else None
            )
            for name, t in sorted(self.topics.items())
        ]

    def lost(self, *, final: bool = False) -> dict[str, int]:
        """Topics with a loss: how many messages each lost."""
        return {r.topic: r.lost for r in self.report(final=final) if r.lost}

    def new_losses(self) -> dict[str, int]:
        """Topics whose loss (gaps, middleware) grew since the last call: the new totals."""
        self.dirty = False
        grown = {t: n for t, n in self.lost().items() if n > self.reported.get(t, 0)}
        self.reported.update(grown)
        return grown

    def values(self, *, final: bool = False) -> dict[str, str]:
        """Key-values for a DiagnosticStatus: `recorded:<topic>`, `lost:<topic>`,
        `published:<topic>` (final, where the simulator said), `lost_total`, and
        `complete` ('true' only if no witness saw a loss)."""
        out: dict[str, str] = {}
        total = 0
        for r in self.report(final=final):
            out[f"recorded:{r.topic}"] = str(r.recorded)
            out[f"lost:{r.topic}"] = str(r.lost)
            if r.published is not None:
                out[f"published:{r.topic}"] = str(r.published)
            total += r.lost
        out["lost_total"] = str(total)
        out["complete"] = "true" if total == 0 else "false"
        out["final"] = "true" if final else "false"
        return out

    def metadata(self) -> str:
        """JSON for the bag's custom_data `gripper_sim.lost`: {topic: lost} of every topic
        seen (0 where nothing was lost), final figures."""
        return json.dumps({r.topic: r.lost for r in self.report(final=True)}, sort_keys=True)
