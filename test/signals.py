"""Child processes that a test interrupts with SIGINT, as a user's Ctrl-C would.

A process started in the background by a non-interactive shell (`cmd &`, nohup, some CI
runners) inherits SIGINT *ignored*, and Python then installs no KeyboardInterrupt
handler: the child would never see the test's SIGINT. `default_sigint` (a `preexec_fn`)
gives the child the default disposition, as a terminal's foreground process has.
"""

from __future__ import annotations

import signal

__all__ = ["default_sigint"]


def default_sigint() -> None:
    """In the child, before exec: SIGINT to its default action."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
