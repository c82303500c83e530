"""Shared-memory ring: torn reads, overruns, waiting without spinning, re-attach."""
import multiprocessing as mp
import time
import uuid

import numpy as np
import pytest

from virtooair.shm.ring import Overrun, Ring, RingError

# A record big enough that copying it is not atomic: every element holds the same value,
# so a torn read shows up as mixed values.
BIG = np.dtype([("seq", "<u8"), ("fill", "<u8", (4096,))])


def _name() -> str:
    return f"vt_test{uuid.uuid4().hex[:8]}_ring"


def _hammer(name: str, n: int) -> None:
    r = Ring.attach(name, BIG)
    for s in range(1, n + 1):
        v = r.claim()
        v["seq"] = s
        v["fill"][:] = s
        r.commit()
    r.close()


@pytest.fixture
def ring():
    made = []

    def make(dtype=BIG, slots=8):
        r = Ring.create(_name(), dtype, slots)
        made.append(r)
        return r
    yield make
    for r in made:
        r.unlink()
        r.close()


def test_never_returns_torn_slot_under_hammering_writer(ring):
    r = ring(slots=4)  # tiny ring: the writer laps the reader constantly
    p = mp.get_context("spawn").Process(target=_hammer, args=(r.name, 20000))
    p.start()
    reader = Ring.attach(r.name, BIG)
    seen = torn = overrun = 0
    deadline = time.monotonic() + 30
    while p.is_alive() or reader.write_seq < 20000:
        if time.monotonic() > deadline:
            break
        res = reader.latest()
        if res is None:
            continue
        try:
            nxt = reader.read(res.seq)
        except Overrun:
            overrun += 1
            continue
        for rec in (res.record, nxt):
            if rec is None:
                continue
            f = rec["fill"]
            if not (f[0] == f[-1] == rec["seq"] and np.all(f == f[0])):
                torn += 1
        seen += 1
    p.join(10)
    assert p.exitcode == 0
    assert seen > 100
    assert torn == 0


def test_next_reports_overrun_for_slow_reader(ring):
    r = ring(dtype=np.dtype([("x", "<u8")]), slots=8)
    for s in range(1, 31):
        r.write({"x": s})
    reader = Ring.attach(r.name, r.dtype)
    res = reader.next(after=0, timeout_s=0)
    assert res is not None and res.missed > 0
    assert res.record["x"] == res.seq and res.seq >= 30 - 8 + 2
    assert reader.overruns == res.missed
    # reading in order from there loses nothing more
    last = res.seq
    while True:
        nxt = reader.next(last, timeout_s=0)
        if nxt is None:
            break
        assert nxt.seq == last + 1 and nxt.missed == 0
        last = nxt.seq
    assert last == 30
    with pytest.raises(Overrun):
        reader.read(1)
    assert reader.read(31) is None  # not written yet


def _late_writer(name, dtype_descr, delay):
    time.sleep(delay)
    r = Ring.attach(name, np.dtype(dtype_descr))
    r.write({"x": 7})


def test_waiting_reader_is_woken_and_sleeps_without_cpu(ring, monkeypatch):
    """The reader sleeps in the kernel (futex) until the deadline or the writer's wake-up,
    instead of polling: counted futex waits and how each ended, not CPU time (which a
    loaded machine moves)."""
    from virtooair.shm import futex
    assert futex.AVAILABLE, "Linux futex expected"
    calls: list[bool] = []
    real_wait = futex.wait

    def counting_wait(addr, expected, timeout_s):
        woken = real_wait(addr, expected, timeout_s)
        calls.append(woken)
        return woken
    monkeypatch.setattr(futex, "wait", counting_wait)
    dt = np.dtype([("x", "<u8")])
    r = ring(dtype=dt)
    reader = Ring.attach(r.name, dt)
    t0 = time.monotonic()
    assert reader.next(0, timeout_s=0.3) is None  # times out
    assert time.monotonic() - t0 >= 0.29
    # one sleep to the deadline, ended by the kernel's timeout (a spurious wake-up or two at most)
    assert 1 <= len(calls) <= 3 and calls[-1] is False, calls
    calls.clear()
    p = mp.get_context("spawn").Process(target=_late_writer, args=(r.name, dt.descr, 0.5))
    p.start()
    res = reader.next(0, timeout_s=60)
    p.join(30)
    assert res is not None and res.record["x"] == 7
    # asleep until the writer's wake-up: a handful of waits (a polling reader makes thousands),
    # the last one woken, not timed out
    assert 1 <= len(calls) <= 5 and calls[-1] is True, calls


def test_reattach_after_writer_restart_keeps_sequence(ring):
    dt = np.dtype([("x", "<u8")])
    r = ring(dtype=dt)
    for s in range(5):
        r.write({"x": s})
    r.close()  # writer process "dies"
    w2 = Ring.attach(r.name, dt)  # restarted writer
    assert w2.write_seq == 5
    assert w2.write({"x": 99}) == 6
    reader = Ring.attach(r.name, dt)
    assert reader.latest().record["x"] == 99 and reader.latest().seq == 6
    w2.close()


def test_attach_refuses_missing_or_different_layout(ring):
    with pytest.raises(RingError, match="does not exist"):
        Ring.attach("vt_nosuch_ring", BIG)
    r = ring(dtype=np.dtype([("x", "<u8")]))
    with pytest.raises(RingError, match="layout"):
        Ring.attach(r.name, np.dtype([("x", "<f8")]))
    with pytest.raises(RingError, match="already exists"):
        Ring.create(r.name, r.dtype, 8)


def test_zero_copy_view_and_validity(ring):
    dt = np.dtype([("img", "u1", (48, 64, 3))])
    r = ring(dtype=dt, slots=2)
    v = r.claim()
    v["img"][:] = 5
    s = r.commit()
    reader = Ring.attach(r.name, dt)
    res = reader.latest(copy=False)
    assert res.record["img"].base is not None and int(res.record["img"][0, 0, 0]) == 5
    assert reader.still_valid(s)
    r.write({"img": np.zeros((48, 64, 3), np.uint8)})
    r.write({"img": np.zeros((48, 64, 3), np.uint8)})
    assert not reader.still_valid(s)  # lapped: the view must be discarded
    del res
    reader.close()
