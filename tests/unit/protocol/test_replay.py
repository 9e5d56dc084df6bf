"""The replay window's bounds against hostile senders (protocol/replay.py): known principals
are never evicted by unknown names (finding 5), a number beyond the clock is refused
unrecorded (finding 6), a principal's processes have windows of their own (finding 8)."""

from __future__ import annotations

from tendernet.protocol.messages import Cancel
from tendernet.protocol.replay import MAX_AHEAD_NS, MAX_PROCESSES, MAX_SENDERS, ReplayWindow, Sequencer, process_of

NOW = 1_800_000_000 * 10**9  # the receiver's wall clock in these tests (2027), in ns


def _window(**kw) -> ReplayWindow:
    return ReplayWindow(clock_ns=lambda: NOW, **kw)


# --- finding 5: eviction --------------------------------------------------------------------


def test_unknown_names_never_evict_a_known_principal_s_window():
    w = _window(window=16, max_senders=10, known=frozenset({"r2", "ops"}))
    assert w.accept("r2", NOW - 100, "r2.7") and w.accept("ops", NOW - 50, "ops.9")
    for k in range(5000):
        assert w.accept(f"ghost{k}", NOW - 10, f"ghost{k}.1")
    assert not w.accept("r2", NOW - 100, "r2.7") and not w.accept("ops", NOW - 50, "ops.9")  # replays
    assert w.dropped == 2
    assert len(w._seen) == 10  # the unknown names' own table stays bounded (LRU among themselves)


def test_an_unknown_name_s_window_is_evicted_only_by_unknown_names():
    w = _window(window=16, max_senders=3)
    for k in range(3):
        w.accept(f"s{k}", NOW - 10)
    w.accept("s3", NOW - 10)  # the least recently heard unknown goes
    assert set(w._seen) == {"s1", "s2", "s3"}


# --- finding 6: sequence poisoning ----------------------------------------------------------


def test_a_number_beyond_the_clock_and_its_allowance_is_refused_and_poisons_nothing():
    w = _window(known=frozenset({"r2"}))
    assert w.accept("r2", NOW - 1000, "r2.7")
    assert not w.accept("r2", 2**63 - 1, "r2.7")  # the poison, under r2's key and process
    assert not w.accept("r2", NOW + MAX_AHEAD_NS + 1, "r2.7")
    assert w.ahead == 2 and w.dropped == 0
    assert w.accept("r2", NOW - 999, "r2.7") and w.accept("r2", NOW - 998, "r2.7")  # r2 still heard
    assert w.check("r2", NOW + MAX_AHEAD_NS + 1, "r2.7") == "ahead"


def test_the_allowance_admits_a_sender_whose_clock_runs_ahead():
    w = _window()
    assert w.accept("r2", NOW + MAX_AHEAD_NS, "r2.7") and w.ahead == 0
    assert MAX_AHEAD_NS == 600 * 10**9  # ten minutes (the module's docstring says why)


def test_the_bound_follows_the_receiver_s_clock():
    now = [NOW]
    w = ReplayWindow(clock_ns=lambda: now[0])
    assert not w.accept("r2", NOW + MAX_AHEAD_NS + 5, "r2.7")
    now[0] += 10
    assert w.accept("r2", NOW + MAX_AHEAD_NS + 5, "r2.7")


def test_unstamped_messages_still_pass():
    w = _window(known=frozenset({"r2"}))
    assert w.accept("r2", 0, "r2.7") and w.accept("r2", 0, "r2.7") and w.check("r2", 0) == "unstamped"


# --- finding 8: a principal's processes -----------------------------------------------------


def test_two_processes_of_one_client_have_windows_of_their_own():
    w = _window(known=frozenset({"feeder"}))
    later, earlier = NOW - 10**6, NOW - 10**9  # started a second apart: far more than the window
    assert w.accept("feeder", later + 1, "feeder.4343")
    assert w.accept("feeder", earlier + 1, "feeder.4242"), "the earlier process fell below the window"
    assert w.accept("feeder", later + 2, "feeder.4343") and w.accept("feeder", earlier + 2, "feeder.4242")
    assert not w.accept("feeder", earlier + 1, "feeder.4242")  # a replay keeps its msg_id: still caught
    assert not w.accept("feeder", later + 2, "feeder.4343")


def test_the_same_for_names_the_receiver_does_not_know():
    w = _window()
    assert w.accept("feeder", NOW - 10, "feeder.2") and w.accept("feeder", NOW - 10**9, "feeder.1")
    assert not w.accept("feeder", NOW - 10**9, "feeder.1")


def test_a_principal_keeps_its_most_recent_processes_and_a_replay_of_an_evicted_one_is_refused():
    w = _window(known=frozenset({"r2"}))
    lives = [(f"r2.{k}", NOW - 10**12 + k * 10**9) for k in range(MAX_PROCESSES + 4)]  # a life a second
    for process, start in lives:
        assert w.accept("r2", start + 1, process)
    assert len(w._known["r2"].procs) == MAX_PROCESSES
    first, start = lives[0]
    assert not w.accept("r2", start + 1, first)  # its window is gone, the floor remembers it
    assert w.accept("r2", NOW - 5, "r2.new")  # a new life numbers from its later clock


def test_a_robot_that_rejoined_is_admitted_whatever_its_numbers():
    w = _window(known=frozenset({"r2"}))
    for k in range(MAX_PROCESSES + 1):
        w.accept("r2", NOW - 10**9 + k, f"r2.{k}")
    assert not w.accept("r2", NOW - 10**12, "r2.back")  # its clock went back: below the floor
    w.restarted("r2")  # ... until its liveliness token came back
    assert w.accept("r2", NOW - 10**12, "r2.back") and w.accept("r2", NOW - 10**12 + 1, "r2.back")
    assert not w.accept("r2", NOW - 10**12, "r2.back")


def test_a_rejoined_robot_s_old_life_is_not_reopened_by_a_replay():
    """After a restart, the old life's window (its own process) stays: a replay of a message
    older than it is not a new life, whatever restarted() said (the new life is a new process)."""
    w = _window(window=8, known=frozenset({"r2"}))
    for s in range(100, 120):
        w.accept("r2", NOW - 10**9 + s, "r2.old")
    w.restarted("r2")
    assert not w.accept("r2", NOW - 10**9 + 100, "r2.old")
    assert w.accept("r2", NOW - 5, "r2.new")


def test_process_of_a_message_id():
    assert process_of("r2.123456789.17") == "r2.123456789"
    assert process_of("feeder.4242.3") == "feeder.4242"
    assert process_of("m") == ""  # a hand-written id: one window per sender, as before


def test_memory_is_bounded_by_the_documented_constants():
    w = _window(window=64, max_senders=50, known=frozenset({f"r{k}" for k in range(5)}))
    seq = Sequencer(NOW - 10**12)
    for k in range(2000):
        msg = seq.stamp(Cancel(sender="x", msg_id="x", order_id="o", job_id="j", robot="r"))
        w.accept(f"r{k % 5}", msg.seq, f"r{k % 5}.{k}")
        w.accept(f"u{k}", msg.seq, f"u{k}.{k}")
    assert len(w._known) == 5 and all(len(p.procs) <= MAX_PROCESSES for p in w._known.values())
    assert len(w._seen) == 50 and MAX_SENDERS == 4096
