"""JSBSim's log, captured: its records are kept for error messages instead of printed."""
from __future__ import annotations

import os

os.environ["JSBSIM_DEBUG"] = "0"  # read when an FGFDMExec is built: no banner, no load/trim log
import jsbsim  # noqa: E402

__all__: list[str] = []  # the adapter's own: aircraft_models.jsbsim.fdm routes JSBSim's log here


class _CapturedLog(jsbsim.FGLogger):
    """Keeps JSBSim's log records (it prints some, e.g. trim failures, even at debug level 0)."""

    def __init__(self) -> None:
        super().__init__()
        self.records: list[str] = []
        self.count = 0  # records seen so far
        self._parts: list[str] = []

    def set_level(self, level) -> None:
        self._parts = []

    def file_location(self, filename: str, line: int) -> None:
        pass

    def message(self, message: str) -> None:
        self._parts.append(message)

    def format(self, format) -> None:
        pass

    def flush(self) -> None:
        text = "".join(self._parts).strip()
        self._parts = []
        if text:
            self.records = self.records[-19:] + [text]
            self.count += 1

    def since(self, count: int) -> str:
        """The records logged after ``count`` records had been seen, joined (at most the last 20)."""
        new = self.records[len(self.records) - min(self.count - count, len(self.records)):]
        return "; ".join(new)


LOG = _CapturedLog()


def silence() -> None:
    """Route JSBSim's log of this thread into :data:`LOG`, unless the application set its own logger.

    Done once per thread rather than per call: swapping loggers costs about 6 us.
    """
    current = jsbsim.get_logger()
    if current is not LOG and type(current) is jsbsim.DefaultLogger:
        jsbsim.set_logger(LOG)


