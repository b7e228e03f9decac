"""sim_node's publication mode: the documented default for its default mode, unless the
user's environment sets it (ros/publication.py)."""

from __future__ import annotations

import os

import pytest

from gripper_sim.ros import publication
from gripper_sim.ros.publication import choose_publication_mode, publication_mode_for


def test_each_mode_has_its_publication_mode() -> None:
    assert publication_mode_for("realtime") == "ASYNCHRONOUS"
    assert publication_mode_for("lockstep") == "SYNCHRONOUS"


@pytest.mark.parametrize(
    ("default_mode", "expected"), [("realtime", "ASYNCHRONOUS"), ("lockstep", "SYNCHRONOUS")]
)
def test_unset_variable_gets_the_default_modes_value(
    monkeypatch: pytest.MonkeyPatch, default_mode: str, expected: str
) -> None:
    monkeypatch.setenv(publication.ENV, "")  # restored (to unset) after the test
    monkeypatch.delenv(publication.ENV)
    # the command line is rcl's: a -p mode rule does not change the default chosen here
    args = ["sim_node", "--ros-args", "-p", "mode:=other"]
    assert choose_publication_mode(args, "gripper_sim", default_mode) == expected
    assert os.environ[publication.ENV] == expected


def test_a_variable_the_user_set_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(publication.ENV, "SYNCHRONOUS")
    assert choose_publication_mode(None, "gripper_sim", "realtime") == "SYNCHRONOUS"
    assert os.environ[publication.ENV] == "SYNCHRONOUS"
