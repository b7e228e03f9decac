"""Animations of a grasp (GIF or MP4) from a simulated trial or from a recorded bag.

Each frame draws the hand and the disk at one instant (gripper_sim.viz.plots.draw_hand), with
the time, the drive phases and the CONTACT bodies overlaid. Frames are taken every
`speed / fps` seconds of simulated time, plus the last instant, so a trial of duration T
gives floor(T fps / speed) + 1 frames (one more if T is not a multiple of the frame
interval). GIFs are written with Pillow, MP4 with the ffmpeg binary of imageio-ffmpeg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import BagError, GripperSimError, InputError
from ..model.engine import PHASES, contact_bodies
from ..model.params import GraspInputs
from .plots import draw_hand, drawing_limits

if TYPE_CHECKING:
    from ..model.engine import Trial

__all__ = ["Frames", "frames_from_trial", "frames_from_bag", "frame_times", "animate"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Frames:
    """The instants an animation can show (one row per recorded step)."""

    inputs: GraspInputs
    t: FloatArray  # s
    q: FloatArray  # (n, 4) closing joint coordinates, rad
    x: FloatArray  # m
    y: FloatArray  # m
    theta: FloatArray  # rad
    contact: npt.NDArray[np.int64]  # CONTACT bits
    phases: tuple[tuple[str, str], ...]  # drive phase of finger 1 and 2 per row
    forces: FloatArray | None  # (n, 5, 2) normal and tangential force per body, N
    title: str = ""


def frames_from_trial(trial: Trial) -> Frames:
    """Frames of a simulated trial."""
    phases = tuple((PHASES[int(a)], PHASES[int(b)]) for a, b in trial.phase)
    forces = np.stack([trial.force_normal, trial.force_tangential], axis=2)
    return Frames(
        inputs=trial.inputs,
        t=trial.t,
        q=trial.q,
        x=trial.x,
        y=trial.y,
        theta=trial.theta,
        contact=trial.contact,
        phases=phases,
        forces=forces,
        title=f"{trial.outcome} ({trial.reason})",
    )


def frames_from_bag(path: str | Path, inputs: GraspInputs) -> Frames:
    """Frames of a recorded trial: /joint_states, /object/pose, /contact/state and
    /grasp/phase of the bag at `path` (the hand's dimensions come from `inputs`)."""
    from ..bags.tools import read_bag_messages
    from ..protocol.messages import CONTACT_STATE, GRASP_PHASE, JOINT_STATES, OBJECT_POSE

    joints: list[tuple[float, list[float]]] = []
    poses: list[tuple[float, float, float, float]] = []
    contacts: list[tuple[float, int]] = []
    phase_msgs: list[tuple[float, tuple[str, str]]] = []
    for topic, _, _, msg in read_bag_messages(path):
        if topic == JOINT_STATES:
            joints.append((_stamp(msg.header.stamp), list(msg.position)))
        elif topic == OBJECT_POSE:
            o = msg.pose.orientation
            theta = 2.0 * math.atan2(float(o.z), float(o.w))
            poses.append(
                (
                    _stamp(msg.header.stamp),
                    float(msg.pose.position.x),
                    float(msg.pose.position.y),
                    theta,
                )
            )
        elif topic == CONTACT_STATE:
            contacts.append((len(contacts), int(msg.data)))
        elif topic == GRASP_PHASE:
            values = {kv.key: kv.value for kv in msg.values}
            phase_msgs.append(
                (_stamp_of_status(msg), (values.get("finger_1", "?"), values.get("finger_2", "?")))
            )
    if not joints or not poses:
        raise BagError(f"{path}: no {JOINT_STATES} or {OBJECT_POSE} messages to animate")
    t = np.array([s for s, _ in joints])
    q = np.array([p for _, p in joints], dtype=np.float64)
    if q.shape[1] != 4:
        raise BagError(f"{path}: {JOINT_STATES} must carry the 4 joints, found {q.shape[1]}")
    pt = np.array([p[0] for p in poses])
    k = np.clip(np.searchsorted(pt, t, side="right") - 1, 0, len(poses) - 1)
    x = np.array([poses[i][1] for i in k])
    y = np.array([poses[i][2] for i in k])
    th = np.array([poses[i][3] for i in k])
    contact = np.zeros(len(t), dtype=np.int64)
    if contacts:  # /contact/state is published with every tick: align by order
        c = np.array([v for _, v in contacts], dtype=np.int64)
        contact[: min(len(c), len(t))] = c[: len(t)]
    phases: list[tuple[str, str]] = []
    j = 0
    current = ("?", "?")
    for s in t:
        while j < len(phase_msgs) and phase_msgs[j][0] <= s:
            current = phase_msgs[j][1]
            j += 1
        phases.append(current)
    return Frames(inputs, t, q, x, y, th, contact, tuple(phases), None, title=str(path))


def _stamp(stamp: object) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)  # type: ignore[attr-defined]


def _stamp_of_status(msg: object) -> float:
    values = {kv.key: kv.value for kv in msg.values}  # type: ignore[attr-defined]
    try:
        return float(values.get("t", values.get("time", "0")))
    except ValueError:
        return 0.0


def frame_times(t_end: float, fps: float, speed: float) -> FloatArray:
    """Simulated times of the frames: every speed/fps s from 0, and the end."""
    if not fps > 0.0 or not math.isfinite(fps):
        raise InputError("fps", fps, "must be a positive number of frames per second")
    if not speed > 0.0 or not math.isfinite(speed):
        raise InputError("speed", speed, "must be > 0 (simulated seconds per real second)")
    step = speed / fps
    n = math.floor(t_end / step + 1e-9) + 1
    times: FloatArray = np.arange(n, dtype=np.float64) * step
    if t_end - times[-1] > 1e-9:
        times = np.append(times, t_end).astype(np.float64)
    return times


def animate(
    frames: Frames,
    path: str | Path,
    *,
    fps: float = 20.0,
    speed: float = 1.0,
    dpi: int = 80,
) -> tuple[Path, int]:
    """Write the animation (.gif or .mp4, by suffix); returns (path, frame count)."""
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise InputError("output", str(out), "must end in .gif or .mp4")
    times = frame_times(float(frames.t[-1]), fps, speed)
    rows = np.clip(np.searchsorted(frames.t, times - 1e-12, side="left"), 0, len(frames.t) - 1)
    inputs = frames.inputs
    limits = drawing_limits(
        inputs,
        [frames.q[0], frames.q[-1]],
        [(float(frames.x[k]), float(frames.y[k])) for k in (0, len(frames.t) - 1)],
    )
    images = [
        _render(frames, int(k), float(tt), limits, dpi) for k, tt in zip(rows, times, strict=True)
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{out.suffix}")
    try:
        if suffix == ".gif":
            from PIL import Image

            pics = [Image.fromarray(im) for im in images]
            pics[0].save(
                tmp,
                save_all=True,
                append_images=pics[1:],
                duration=round(1000 / fps),
                loop=0,
                optimize=False,
            )
        else:
            _write_mp4(images, tmp, fps)
        tmp.replace(out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out, len(images)


def _render(
    frames: Frames, k: int, t: float, limits: Sequence[float], dpi: int
) -> npt.NDArray[np.uint8]:
    fig = Figure(figsize=(6.4, 3.9), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.11, 0.17, 0.86, 0.74))
    forces = frames.forces[k] if frames.forces is not None else None
    draw_hand(
        ax,
        frames.inputs,
        frames.q[k],
        float(frames.x[k]),
        float(frames.y[k]),
        float(frames.theta[k]),
        contacts=int(frames.contact[k]),
        forces=forces,
        scale_note=False,
    )
    x0, x1, y0, y1 = limits
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    bodies = "+".join(contact_bodies(int(frames.contact[k]))) or "none"
    p1, p2 = frames.phases[k]
    ax.set_title(
        f"t = {t:6.3f} s   drive {p1} / {p2}   CONTACT {bodies}", fontsize=9, family="monospace"
    )
    if frames.title:
        fig.text(0.99, 0.01, frames.title, ha="right", fontsize=7, color="0.35")
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[:, :, :3])


def _write_mp4(images: Sequence[npt.NDArray[np.uint8]], path: Path, fps: float) -> None:
    import subprocess

    try:
        import imageio_ffmpeg
    except ImportError:  # pragma: no cover - a dependency of the package
        raise InputError("output", str(path), "MP4 needs imageio-ffmpeg; write a .gif") from None
    h, w = images[0].shape[:2]
    h2, w2 = h - h % 2, w - w % 2  # yuv420p needs even sizes
    cmd = [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w2}x{h2}",
        "-r",
        f"{fps:g}",
        "-i",
        "-",
        "-pix_fmt",
        "yuv420p",
        "-vcodec",
        "libx264",
        "-f",
        "mp4",
        str(path),
    ]
    proc = subprocess.run(
        cmd,
        input=b"".join(im[:h2, :w2].tobytes() for im in images),
        capture_output=True,
        check=False,
    )
    if proc.returncode != 0:
        err = proc.stderr.decode(errors="replace")[-200:]
        raise GripperSimError(f"ffmpeg failed writing {path}: {err}")
