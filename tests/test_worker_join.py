"""A Dask scheduler's workers are waited for by a count of asks, not a clock
(issue 28, item 7): base.has_a_worker asks the scheduler its own count of
workers up to WORKER_CHECKS times, whatever each answer takes."""
from __future__ import annotations

from workbook.base import WORKER_CHECKS, has_a_worker


class Scheduler:
    """A stand-in client whose scheduler reports `counts` workers, one answer per ask."""

    def __init__(self, counts):
        self.counts, self.asked = list(counts), 0

    def scheduler_info(self, n_workers=-1):
        self.asked += 1
        return {"type": "Scheduler", "n_workers": self.counts.pop(0) if self.counts else 0, "workers": {}}


def test_a_worker_that_joins_on_the_last_ask_is_found():
    client = Scheduler([0] * (WORKER_CHECKS - 1) + [1])
    assert has_a_worker(client, pause=0.0) and client.asked == WORKER_CHECKS


def test_a_scheduler_with_no_worker_is_asked_exactly_the_count_then_refused():
    client = Scheduler([])
    assert not has_a_worker(client, pause=0.0) and client.asked == WORKER_CHECKS


def test_a_worker_already_there_is_found_on_the_first_ask():
    client = Scheduler([2])
    assert has_a_worker(client, pause=0.0) and client.asked == 1
