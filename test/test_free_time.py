"""nodes/free_time.FreeTime: the estimator's waits count only the time it was free to read its input."""

from __future__ import annotations

import time

import pytest

from evarobot_lowlevel.nodes.free_time import FreeTime


@pytest.mark.timeout(30)
def test_time_inside_callbacks_does_not_count() -> None:
    free = FreeTime(max_gap_s=10.0)
    start = free.begin()
    time.sleep(0.3)  # a long callback: a backlog run through the estimator
    free.end()
    time.sleep(0.05)
    gap = free.begin() - start
    assert 0.04 <= gap < 0.25, gap


@pytest.mark.timeout(30)
def test_a_long_gap_counts_as_max_gap() -> None:
    free = FreeTime(max_gap_s=0.1)
    free.begin()
    free.end()
    time.sleep(0.4)  # the process stopped or starved: it could not have read anything
    before = free.free_s
    assert free.begin() - before == pytest.approx(0.1)


@pytest.mark.timeout(30)
def test_idle_time_between_callbacks_counts() -> None:
    free = FreeTime(max_gap_s=0.2)
    free.begin()
    for _ in range(10):  # a node idle on its 0.1 s timer counts nearly all of the wall time
        free.end()
        time.sleep(0.02)
        free.begin()
    assert 0.19 <= free.free_s < 0.6, free.free_s


@pytest.mark.timeout(30)
def test_a_begin_without_end_adds_nothing() -> None:
    free = FreeTime()
    first = free.begin()
    time.sleep(0.05)
    assert free.begin() == first
