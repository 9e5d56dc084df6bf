"""Authority over an order follows stated claims (epoch, tenderer), not each peer's election (issue 8)."""

from __future__ import annotations

import itertools

from tendernet.agent.roles.election import Claim, outranks, ranking


def test_a_higher_epoch_wins_and_a_lower_one_loses_whoever_states_it():
    first, second = ranking("o", ["a", "b"])
    assert outranks("o", Claim(2, second), Claim(1, first))
    assert not outranks("o", Claim(0, first), Claim(1, second))


def test_any_stated_claim_beats_none_heard():
    assert outranks("o", Claim(0, "a"), None)


def test_the_known_tenderer_stating_again_is_no_contest():
    for robot in "abc":
        assert outranks("o", Claim(3, robot), Claim(3, robot))


def test_a_tie_is_broken_between_the_two_claimants_never_by_a_third_robot():
    """The old rule asked the present election, which may elect a robot that tenders
    nothing: then each claimant lost to it and a peer refused both forever."""
    robots = [f"r{k}" for k in range(6)]
    for a, b in itertools.permutations(robots, 2):
        wins_a, wins_b = outranks("o", Claim(1, a), Claim(1, b)), outranks("o", Claim(1, b), Claim(1, a))
        assert wins_a != wins_b  # exactly one of the two, whichever was heard first
        assert wins_a == (ranking("o", [a, b])[0] == a)


def test_every_order_of_hearing_the_claims_ends_with_the_same_belief():
    claims = [Claim(1, "r1"), Claim(1, "r4"), Claim(2, "r2"), Claim(0, "r5"), Claim(2, "r3")]
    ends = set()
    for heard in itertools.permutations(claims):
        known = None
        for c in heard:
            if outranks("o", c, known):
                known = c
        ends.add(known)
    assert len(ends) == 1 and next(iter(ends)).epoch == 2
