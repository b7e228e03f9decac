"""Where sim_node's messages go besides its publishers: the Foxglove live view
(`foxglove_port`) and the in-process bags (`record_output`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from ..bags.recording import SimRecording, default_bag_name
from ..bags.writer import to_bag_qos
from ..errors import BagError, InputError
from ..live.server import LiveView, open_live_view
from ..protocol import messages as m
from ..protocol import scene
from ..protocol import ticks as live
from . import msgs as rm
from .tf_publisher import TF_QOS

__all__ = ["RECORDED_QOS", "Sink", "SimSinks"]

#: QoS of each topic sim_node writes into its own bags (as offered in the graph).
RECORDED_QOS = {
    topic: rm.latched_qos(10 if topic in (m.TRIAL_STATUS, m.GRASP_PHASE, m.GRASP_OUTCOME) else 1)
    if topic in live.LATCHED_TOPICS
    else rm.DATA_QOS  # grasp_controller's
    if topic == m.JOINT_COMMANDS
    else TF_QOS
    if topic == scene.TF_TOPIC
    else rm.STREAM_QOS
    for topic in live.TYPES
}


class Sink(Protocol):
    """A receiver of sim_node's messages (LiveView, SimRecording)."""

    @property
    def watched(self) -> bool: ...

    def log(self, topic: str, typename: str, data: bytes, log_ns: int) -> object: ...


class SimSinks:
    """The live view and the own bags of one sim_node, opened from its parameters."""

    def __init__(self, node: Any) -> None:
        """InputError (exit 2) for a taken port, a host that is not a loopback address, a
        bad split or bag name, or a bag that exists already."""
        self._logger = node.get_logger()
        self._live: LiveView | None = None
        self._recording: SimRecording | None = self._open_recording(node)
        try:
            self._live = self._open_live_view(node)
        except BaseException:
            self.close()
            raise
        self.sinks: list[Sink] = [s for s in (self._live, self._recording) if s is not None]
        self.recorded: dict[str, int] = {}  # topic: messages written into the own bags

    def __bool__(self) -> bool:
        return bool(self.sinks)

    def watched(self) -> list[Sink]:
        """The sinks that take per-tick messages now (a live view with a client)."""
        return [sink for sink in self.sinks if sink.watched]

    def log(self, topic: str, data: bytes, log_ns: int) -> None:
        """One message to every sink, logged at sim time `log_ns` (counted in `recorded`
        when the own bags wrote it)."""
        typename, ns = live.TYPES[topic], max(log_ns, 0)
        if self._live is not None:
            self._live.log(topic, typename, data, ns)
        if self._recording is not None and self._recording.log(topic, typename, data, ns):
            self.recorded[topic] = self.recorded.get(topic, 0) + 1

    def recorded_values(self) -> dict[str, str]:
        """`recorded:<topic>` of the own bags, for /diagnostics (as the recorder node's):
        e.g. ros-sweep stops the nodes once every outcome is recorded."""
        return {f"recorded:{t}": str(n) for t, n in sorted(self.recorded.items())}

    def _open_live_view(self, node: Any) -> LiveView | None:
        port = int(node.get_parameter("foxglove_port").value)
        if port == 0:
            return None
        host = str(node.get_parameter("foxglove_host").value)
        try:
            view = open_live_view(host, port)
        except InputError as exc:
            raise InputError(f"foxglove_{exc.field}", exc.value, exc.allowed) from None
        self._logger.info(
            f"live view: {view.url} (Foxglove: Open connection -> Foxglove WebSocket)"
        )
        return view

    def _open_recording(self, node: Any) -> SimRecording | None:
        output = str(node.get_parameter("record_output").value)
        if not output:
            return None
        name = str(node.get_parameter("record_bag_name").value) or default_bag_name()
        split = str(node.get_parameter("record_split").value)
        qos = {topic: to_bag_qos(q) for topic, q in RECORDED_QOS.items()}
        recording = SimRecording(Path(output), name, split, qos, once=live.FRAME_TOPICS)
        self._logger.info(
            f"recording in-process to {output}/{name}"
            + ("_trial<NNNN>" if recording.split == "trial" else "")
        )
        return recording

    def close(self) -> None:
        """Stop the live view and close the own bags (metadata.yaml written)."""
        if self._live is not None:
            self._live.close()
            self._live = None
        if self._recording is not None:
            recording, self._recording = self._recording, None
            try:
                for path, counts in recording.close():
                    self._logger.info(f"closed {path}: {sum(counts.values())} messages")
            except BagError as exc:
                self._logger.error(str(exc))
        self.sinks = []
