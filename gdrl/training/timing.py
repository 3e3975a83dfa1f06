"""Where a run's time goes, by named phase: a context manager per phase, plus seconds measured
elsewhere (the simulator's own, from TorchRL's ``Timer`` transform) moved between phases."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import TypeVar

__all__ = ["PhaseTimer", "timed"]

T = TypeVar("T")


class PhaseTimer:
    """Seconds per phase. ``with timer("replay"): ...`` adds the block's wall time to it."""

    def __init__(self, phases: Sequence[str]) -> None:
        self.seconds = dict.fromkeys(phases, 0.0)

    @contextmanager
    def __call__(self, phase: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[phase] += time.perf_counter() - start

    def move(self, seconds: float, source: str, target: str) -> None:
        """Re-books ``seconds`` of ``source`` as ``target`` (a part measured inside it)."""
        self.seconds[source] -= seconds
        self.seconds[target] += seconds

    @property
    def total(self) -> float:
        return sum(self.seconds.values())

    def shares(self) -> dict[str, float]:
        total = self.total
        return {k: v / total for k, v in self.seconds.items()} if total else {}


def timed(items: Iterable[T], timer: PhaseTimer, phase: str) -> Iterator[T]:
    """``items``, with the time spent producing each one (a collector's batch, say) in ``phase``."""
    iterator = iter(items)
    while True:
        with timer(phase):
            try:
                item = next(iterator)
            except StopIteration:
                return
        yield item
