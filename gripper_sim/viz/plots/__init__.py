"""Pictures of one grasp: the hand and disk to scale, the object's trajectory, snapshots at
every contact event, and the joint/contact time series.

Every drawing is in frame `palm` in millimetres (the paper's user units), angles in
degrees. Bodies are drawn in their real shapes (docs/MODEL.md section 2): each link is the
capsule of its joint-to-tip segment with radius E (so it is 2E thick), the palm is the
capsule of radius P_O between the lower joints. Force arrows show the force *on the
object* (normal plus tangential), drawn from the contact point on the disk's rim.

Only matplotlib's object API is used (a `Figure` on an Agg canvas): nothing touches pyplot
or the global rcParams, so plotting from a library or a thread leaves no state behind.
"""

from .hand import (
    BODY_COLORS,
    DPI,
    bar_outline,
    body_outline,
    capsule_outline,
    draw_hand,
    drawing_limits,
)
from .series import plot_time_series
from .trajectory import plot_snapshots, plot_trajectory, snapshot_rows

__all__ = [
    "DPI",
    "BODY_COLORS",
    "bar_outline",
    "body_outline",
    "capsule_outline",
    "draw_hand",
    "drawing_limits",
    "snapshot_rows",
    "plot_trajectory",
    "plot_snapshots",
    "plot_time_series",
]
