"""The three conducting rules hold for any sequence of requests, releases and changes of the
society, on the exclusive manipulator and on the shared camera."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from lvibra.society.authority import (
    CAMERA,
    MANIPULATOR,
    AuthorityStructure,
    fixed_authority,
)
from lvibra.society.messages import Kind
from lvibra.society.resources import ResourceManager

AGENTS = ["a", "b", "c", "d", "e"]
operation = st.tuples(
    st.sampled_from(["request", "release", "disable", "enable"]),
    st.sampled_from(AGENTS),
    st.sampled_from([MANIPULATOR, CAMERA]),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.integers(0, 3), min_size=5, max_size=5), st.lists(operation, max_size=60))
def test_rules_hold_over_random_sequences(priorities, ops):
    authority = AuthorityStructure()
    for agent, p in zip(AGENTS, priorities, strict=True):
        authority.set(MANIPULATOR, agent, p)
        authority.set(CAMERA, agent, 0)
    rm = ResourceManager(authority, {MANIPULATOR: True, CAMERA: False})
    for agent in AGENTS[:3]:
        rm.enable(agent)
    pending: set[str] = set()  # denied manipulator requests not withdrawn since (the spec's view)
    for kind, agent, resource in ops:
        before = rm.holder(MANIPULATOR)
        successor = rm.next_holder(MANIPULATOR)
        enabled_before = set(rm.enabled)
        if kind == "request":
            messages = rm.request(agent, resource)
        elif kind == "release":
            messages = rm.release(agent, resource)
        elif kind == "disable":
            messages = rm.disable(agent)
        else:
            rm.enable(agent)
            messages = []
        after = rm.holder(MANIPULATOR)
        grants = [m for m in messages if m.kind is Kind.GRANT]

        # Rule 1: one holder of the manipulator at most, and it is an enabled agent.
        assert len(rm.resources[MANIPULATOR].holders) <= 1
        assert after is None or after in rm.enabled
        # Nobody disabled is granted anything.
        assert all(m.receiver in rm.enabled for m in grants)
        if resource == CAMERA and kind == "request" and agent in enabled_before:
            assert rm.holds(agent, CAMERA)  # the camera never conflicts

        if resource != MANIPULATOR and kind in ("request", "release"):
            continue
        holder_left = kind in ("release", "disable") and agent == before
        if after != before and after is not None and not holder_left:
            # A change of holder without a release: the newcomer asked and outranks (rule 2).
            assert kind == "request" and agent == after
            assert before is None or authority.outranks(MANIPULATOR, after, before)
            if before is not None:
                assert any(m.kind is Kind.PREEMPT and m.receiver == before for m in messages)
        if (kind == "request" and before is not None and agent != before and agent in enabled_before
                and not authority.outranks(MANIPULATOR, agent, before)):
            # Rule 3: an equal or higher holder keeps it; the requester is denied and waits.
            assert after == before and any(m.kind is Kind.DENY for m in messages)
        if holder_left:
            assert after == successor  # next_holder said who would get it
            waiting = [a for a in pending if a in rm.enabled and a != agent]
            if waiting:
                best = max(authority.priority(MANIPULATOR, a) for a in waiting)
                assert after is not None and authority.priority(MANIPULATOR, after) == best
        # Keep the spec's view of who is waiting.
        if kind == "request" and resource == MANIPULATOR and agent in enabled_before and after != agent:
            pending.add(agent)
        if kind == "request" and resource == MANIPULATOR and before is not None and after == agent != before:
            pending.add(before)  # preempted: it waits to get the arm back
        if kind in ("release", "disable"):
            pending.discard(agent)
        if after is not None:
            pending.discard(after)


def test_fixed_authority_ranks_collision_over_cleaning_over_assembly():
    authority = fixed_authority()
    assert authority.ranking(MANIPULATOR) == ["collision", "cleaning", "assembly"]
    rm = ResourceManager(authority, {MANIPULATOR: True, CAMERA: False})
    for agent in ("collision", "cleaning", "assembly"):
        rm.enable(agent)
    assert rm.request("assembly", MANIPULATOR)[0].kind is Kind.GRANT
    preempt, grant = rm.request("collision", MANIPULATOR)
    assert (preempt.kind, preempt.receiver, grant.receiver) == (Kind.PREEMPT, "assembly", "collision")
    assert rm.request("cleaning", MANIPULATOR)[0].kind is Kind.DENY  # rule 3
    (_release, regrant) = rm.release("collision", MANIPULATOR)
    assert regrant.kind is Kind.GRANT and regrant.receiver == "cleaning"  # highest waiting


def test_disabled_agent_is_never_granted_again_and_a_new_one_is():
    rm = ResourceManager(fixed_authority(), {MANIPULATOR: True, CAMERA: False})
    for agent in ("cleaning", "assembly"):
        rm.enable(agent)
    rm.request("cleaning", MANIPULATOR)
    rm.request("assembly", MANIPULATOR)  # waits
    rm.disable("assembly")
    messages = rm.release("cleaning", MANIPULATOR)
    assert [m.kind for m in messages] == [Kind.RELEASE]  # the disabled waiter is passed over
    assert rm.request("assembly", MANIPULATOR)[0].kind is Kind.DENY
    assert rm.holder(MANIPULATOR) is None
    rm.enable("collision")  # added at run time
    assert rm.request("collision", MANIPULATOR)[0].kind is Kind.GRANT
