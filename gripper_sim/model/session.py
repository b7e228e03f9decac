"""`TrialSession`: one trial at a time over the engine, with no ROS in it.

A session holds the current trial: its id, the client request it was opened for (a
repeated request is recognised, `served`), its state (READY -> RUNNING -> ENDED), its
step count and termination, and a pause with a step budget. `tick(cmd)` runs one tick
under a joint speed command from outside (sim_node: the controller's /joint_commands);
`drive(d, budget)` runs up to `budget` ticks of an in-process `Drive` (`simulate()`).
Both go through the compiled `core.trial.trial_tick`, the one copy of the trial's end
rules that the grid engine runs too (`core.trial.run_steps`).

    session = TrialSession(inputs)
    drive = Drive(inputs)
    session.drive(drive)          # to the end of the trial
    session.result()              # (outcome, reason, contact bodies)
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core import layout as L
from ..core.step import make_workspace
from ..core.trial import N_REC, finish, max_steps, run_steps, trial_tick
from ..errors import InputError
from ..protocol import status as ps
from ..protocol.status import ENDED, READY, RUNNING
from .engine import OUTCOMES, REASONS, TERMINATIONS, Drive, Engine, contact_bodies
from .params import GraspInputs

__all__ = ["READY", "RUNNING", "ENDED", "TrialSession"]

FloatArray = npt.NDArray[np.float64]

_STEPPED = (L.TERM_RUNNING, L.TERM_LEFT_WORKSPACE)
SERVED_REQUESTS = 1000  # request ids remembered: a repeat of one of them opens no trial


class TrialSession:
    """The current trial over one `Engine` (see the module docstring)."""

    def __init__(self, inputs: GraspInputs, *, first_id: int = 1, request: str = "") -> None:
        if first_id < 1:
            raise InputError("first_id", first_id, "a trial id >= 1")
        self._trial_id = first_id - 1
        self._paused = False
        self._budget = 0
        self._ws = make_workspace()
        self._served: OrderedDict[str, int] = OrderedDict()  # request id -> its trial
        self.new_trial(inputs, request)

    # ------------------------------------------------------------------ trials
    def new_trial(self, inputs: GraspInputs, request: str = "") -> int:
        """Open hand, disk at rest at (x_i, y_i) of `inputs`: the next trial id, READY,
        opened for the client's `request` id ('': none). InputError (and the current trial
        kept) when the start overlaps the hand or `request` opened a trial already."""
        if request and request in self._served:
            raise InputError(
                "trial_request", request, f"trial {self._served[request]} was opened for it"
            )
        engine = Engine(inputs)
        engine.reset()  # checks the start
        self._engine = engine
        self._prm, self._st = engine.arrays
        self._inputs = inputs
        self._n_max = int(max_steps(self._prm))
        self._trial_id += 1
        self._request = request
        if request:
            self._served[request] = self._trial_id
            while len(self._served) > SERVED_REQUESTS:
                self._served.popitem(last=False)
        self._state = READY
        self._term = L.TERM_RUNNING
        self._k = 0
        return self._trial_id

    def tick(self, cmd: list[float]) -> bool:
        """One tick under the joint speed command `cmd` (rad/s, closing-positive); True if
        the engine stepped. Before the end: `trial_tick`'s rules (READY becomes RUNNING
        with the first step). After it the hand may only open: a command with no closing
        speed and some opening one moves it; anything else is ignored."""
        if self._state == ENDED:
            if max(cmd) > 0.0 or min(cmd) >= 0.0:
                return False
            self._engine.step(cmd)
            return True
        c = np.ascontiguousarray(cmd, dtype=np.float64)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise InputError("command", c.tolist(), "need 4 finite joint speeds in rad/s")
        term = int(trial_tick(self._prm, self._st, c, self._ws, self._k, self._n_max))
        stepped = term in _STEPPED
        if stepped:
            self._k += 1
            self._state = RUNNING
        if term != L.TERM_RUNNING:
            self._end(term)
        return stepped

    def drive(self, drive: Drive, budget: int | None = None, rec: FloatArray | None = None) -> int:
        """Up to `budget` ticks (default: to the end) of `drive` commanding the engine;
        row k of `rec` ((n, N_REC), absolute step numbers) gets the state and drive phases
        after step k. Returns the number of steps taken."""
        if self._state == ENDED:
            return 0
        n = self._n_max + 1 if budget is None else int(budget)
        if n < 0:
            raise InputError("budget", budget, "a number of ticks >= 0")
        rows = np.zeros((0, N_REC)) if rec is None else rec
        phases, cmd = drive.arrays
        k0 = self._k
        k, term = run_steps(
            self._prm, self._st, phases, cmd, self._ws, self._k, self._n_max, n, rows
        )
        self._k = int(k)
        if self._k > k0:
            self._state = RUNNING
        if int(term) != L.TERM_RUNNING:
            self._end(int(term))
        return self._k - k0

    def _end(self, term: int) -> None:
        self._state = ENDED
        self._term = term

    def result(self) -> tuple[str, str, list[str]]:
        """(outcome, reason, contact bodies): of the end, or of the grasp as it stands."""
        outcome, reason, mask = finish(self._prm, self._st, self._term)
        return OUTCOMES[int(outcome)], REASONS[int(reason)], contact_bodies(int(mask))

    def status_values(self) -> dict[str, Any]:
        """The trial's own key/values of /trial/status (protocol.status names the keys)."""
        engine = self._engine
        x, y, theta = engine.pose
        return {
            ps.TRIAL_ID: self._trial_id,
            ps.STATE: self._state,
            ps.REQUEST_ID: self._request,
            ps.TERMINATION: self.termination,
            "paused": self._paused,
            "tick": self._k,
            "t": engine.t,
            "q": engine.q.tolist(),
            "x": x,
            "y": y,
            "theta": theta,
            "contact": engine.contact,
        }

    # ------------------------------------------------------------------ pause
    def pause(self) -> bool:
        """Pause (the step budget emptied); False if paused already."""
        if self._paused:
            return False
        self._paused, self._budget = True, 0
        return True

    def resume(self) -> bool:
        """Resume; False if not paused."""
        if not self._paused:
            return False
        self._paused = False
        return True

    def grant(self, ticks: int) -> int:
        """While paused: `ticks` more ticks may run; the budget now."""
        if ticks < 1:
            raise InputError("ticks", ticks, "a number of ticks >= 1")
        self._budget += ticks
        return self._budget

    def take_tick(self) -> bool:
        """Whether a tick may run now: not paused, or paused with budget left (one of it
        is used)."""
        if not self._paused:
            return True
        if self._budget <= 0:
            return False
        self._budget -= 1
        return True

    @property
    def may_tick(self) -> bool:
        """`take_tick` would say yes (nothing used)."""
        return not self._paused or self._budget > 0

    # ------------------------------------------------------------------ state
    @property
    def engine(self) -> Engine:
        return self._engine

    @property
    def inputs(self) -> GraspInputs:
        """The inputs of the current trial."""
        return self._inputs

    @property
    def trial_id(self) -> int:
        return self._trial_id

    @property
    def request_id(self) -> str:
        """The client's request id the current trial was opened for ('': none)."""
        return self._request

    def served(self, request: str) -> int | None:
        """The trial opened for `request` (None: none of the last SERVED_REQUESTS)."""
        return self._served.get(request)

    @property
    def state(self) -> str:
        return self._state

    @property
    def termination(self) -> str:
        return TERMINATIONS[self._term]

    @property
    def steps(self) -> int:
        """Steps of the current trial so far."""
        return self._k

    @property
    def stepped_last(self) -> bool:
        """The trial ended with a step (left the workspace), not before one."""
        return self._term == L.TERM_LEFT_WORKSPACE

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def budget(self) -> int:
        return self._budget
