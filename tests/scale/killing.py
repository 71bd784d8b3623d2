"""A runner whose first chunk kills its worker: what a job must survive unchanged."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lvibra.scale.runner import Backend, Runner


class KillOnce:
    """``fn`` that ends its process (as SIGKILL or the OOM killer would: no clean-up) the first
    time any worker calls it; the marker file says it already did."""

    def __init__(self, fn: Any, marker: Path) -> None:
        self.fn, self.marker = fn, marker

    def __call__(self, shared: Any, chunk: Any) -> Any:
        try:
            fd = os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return self.fn(shared, chunk)
        os.close(fd)
        os._exit(9)


@dataclass(frozen=True)
class KillingRunner(Runner):
    """A Runner (pool or Ray) one of whose workers dies in its first chunk."""

    marker: Path = Path()

    def map(self, fn: Any, shared: Any, chunks: Any, progress: Any = None, started: Any = None) -> list[Any]:
        assert self.backend is not Backend.LOCAL, "the local backend would kill the tests"
        return super().map(KillOnce(fn, self.marker), shared, chunks, progress, started)
