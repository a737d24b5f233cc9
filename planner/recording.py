"""Rerun logging of the formation search. A logging failure warns once and never stops the search."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np


class SearchRecorder:
    """Logs each iteration's best image and the score curves to a Rerun recording (.rrd).

    ``strict=True`` (tests) lets logging errors raise instead of warning once.
    """

    def __init__(self, path: Path, application_id: str = "clipswarm-plan", strict: bool = False) -> None:
        self._strict = strict
        self._warned = False
        self._rr: Any = None
        self._stream: Any = None
        try:
            import rerun as rr

            Path(path).parent.mkdir(parents=True, exist_ok=True)
            self._stream = rr.RecordingStream(application_id)
            self._stream.save(str(path))
            self._rr = rr
        except Exception as exc:  # noqa: BLE001 - any logging failure is non-fatal by design
            self._fail(exc)

    def _fail(self, exc: Exception) -> None:
        if self._strict:
            raise exc
        if not self._warned:
            warnings.warn(f"Rerun logging disabled: {exc}", RuntimeWarning, stacklevel=3)
            self._warned = True
        self._rr = None

    def log_iteration(self, word: str, iteration: int, image: np.ndarray, best: float, mean: float) -> None:
        """Log the best image (H, W, 3) uint8 and the best/mean scores at ``iteration``."""
        if self._rr is None:
            return
        rr, rec = self._rr, self._stream
        try:
            rec.set_time("iteration", sequence=iteration)
            rec.log(f"plan/{word}/iteration", rr.Image(image))
            rec.log(f"plan/{word}/score/best", rr.Scalars(best))
            rec.log(f"plan/{word}/score/mean", rr.Scalars(mean))
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def log_points(self, word: str, iteration: int, points: np.ndarray, rgb: tuple[int, int, int]) -> None:
        """Log the final M drone positions (M, 2) of a word."""
        if self._rr is None:
            return
        try:
            self._stream.set_time("iteration", sequence=iteration)
            self._stream.log(f"plan/{word}/drones", self._rr.Points2D(points * [1, -1], colors=[rgb], radii=0.012))
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def close(self) -> None:
        """Flush and close the recording."""
        if self._stream is not None:
            try:
                self._stream.flush()
                self._stream.disconnect()
            except Exception as exc:  # noqa: BLE001
                self._fail(exc)
