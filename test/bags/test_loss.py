"""Loss accounting (bags/loss.py), ROS-free: the published:<topic> decoder, stamp gaps,
middleware counts, and what a bag's report says."""

from __future__ import annotations

import json

from hypothesis import given
from hypothesis import strategies as st

from gripper_sim.bags.loss import LossCounter, published_counts

MS = 1_000_000


def test_published_counts_reads_the_sims_keys_and_tolerates_their_absence() -> None:
    values = {
        "trial_id": "3",
        "published:/joint_states": "1629",
        "published:/clock": " 1629 ",
        "published:/bad": "-1",
        "published:/worse": "12.5",
        "published:no_slash": "4",
        "publishedX": "9",
    }
    assert published_counts(values) == {"/joint_states": 1629, "/clock": 1629}
    assert published_counts({"trial_id": "3", "state": "ended"}) == {}  # an older sim


@given(st.dictionaries(st.sampled_from(["/a", "/b/c", "/joint_states"]), st.integers(0, 10**9)))
def test_published_counts_round_trip(counts: dict[str, int]) -> None:
    values = {f"published:{t}": str(n) for t, n in counts.items()}
    assert published_counts(values) == counts


def test_gaps_in_joint_states_are_counted_once_the_period_is_known() -> None:
    loss = LossCounter()
    loss.took("/joint_states", 0)
    loss.took("/joint_states", 5 * MS)  # period unknown yet: no gap counted
    loss.status({"trial_id": "1", "input.dt": "0.001"})
    for k in (6, 7, 7, 10, 11):  # a republished state (7) is no gap; 8, 9 are lost
        loss.took("/joint_states", k * MS)
    loss.took("/clock", 50 * MS)  # not a gap topic
    assert loss.lost() == {"/joint_states": 2}
    assert loss.new_losses() == {"/joint_states": 2}
    assert loss.new_losses() == {}  # said once


def test_middleware_counts_and_published_counts_are_witnesses_too() -> None:
    loss = LossCounter(trial=2)
    for _ in range(7):
        loss.took("/object/pose", 0)
    loss.lost_by_middleware("/joint_commands", 3)
    loss.status({"trial_id": "1", "published:/object/pose": "100"})  # another trial's
    loss.status({"trial_id": "2", "published:/object/pose": "9"})
    assert loss.lost() == {"/joint_commands": 3}  # published counts only when final
    assert loss.lost(final=True) == {"/joint_commands": 3, "/object/pose": 2}
    values = loss.values(final=True)
    assert values["lost:/object/pose"] == "2" and values["published:/object/pose"] == "9"
    assert values["lost_total"] == "5" and values["complete"] == "false"
    assert json.loads(loss.metadata()) == {"/joint_commands": 3, "/object/pose": 2}


def test_a_session_adds_up_the_trials_published_counts() -> None:
    loss = LossCounter()
    for _ in range(15):
        loss.took("/joint_states", None)
    loss.status({"trial_id": "1", "published:/joint_states": "5"})
    loss.status({"trial_id": "2", "published:/joint_states": "3"})
    loss.status({"trial_id": "2", "published:/joint_states": "10"})  # later, final
    assert loss.lost(final=True) == {}
    values = loss.values(final=True)
    assert values["complete"] == "true" and values["published:/joint_states"] == "15"


def test_an_older_bag_without_published_counts_reports_no_loss_it_cannot_see() -> None:
    loss = LossCounter(trial=1)
    loss.took("/joint_states", 0)
    loss.status({"trial_id": "1", "state": "ended"})
    assert loss.values(final=True)["complete"] == "true"
