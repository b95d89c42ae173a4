"""A run's figures drawn in a child process, beside the parent's own work (issue 25: drawing both figures of a
long JSBSim run, with matplotlib's import, takes about 1.5 s, as long as the rest of the run's output).

:meth:`Plotter.start` forks before the flight; while the parent flies, the child imports matplotlib and the
figures' module, then waits on a pipe. :meth:`Plotter.draw` hands it the outcome and the (staging) directory
(a pickle: about 20 ms for a 900 s run), and the parent writes the time series while the child draws;
:meth:`Plotter.wait` returns the figures' paths, or raises the child's exception as drawing in-process would.
A child that cannot be reached or dies (or a machine without ``fork``, or with one core: :meth:`start` then gives
None) is replaced by drawing in the parent, so the result is the same either way.

The child never outlives the parent's use of it: :meth:`close` (the caller's ``finally``) kills it if it still
runs, so an error or a signal in the parent leaves no process drawing into a staging directory being removed.
The child takes SIGINT/SIGTERM with the default action (a Ctrl-C reaches the whole process group; the parent
reports it) and leaves through ``os._exit``: none of the parent's clean-up runs twice.
"""
from __future__ import annotations

import os
import pickle
import signal
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from harness.run import ScenarioOutcome

__all__ = ["Plotter"]


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _read_all(fd: int) -> bytes:
    chunks: list[bytes] = []
    while True:
        b = os.read(fd, 1 << 20)
        if not b:
            return b"".join(chunks)
        chunks.append(b)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _child(jobs: int, answers: int) -> None:
    """The child's life: import, wait for one job, draw, answer; never returns."""
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_DFL)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401  (imported now, while the parent flies)

        from harness.report.plots import plot_outcome

        job = _read_all(jobs)
        if job:  # empty: the parent closed the pipe without a job (no plots after all, or an error)
            outcome, directory = pickle.loads(job)
            try:
                answer = pickle.dumps(("ok", plot_outcome(outcome, directory)))
            except Exception as exc:  # the parent raises it, as drawing in-process would
                try:
                    answer = pickle.dumps(("error", exc))
                except Exception:
                    answer = pickle.dumps(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
            _write_all(answers, answer)
    except BaseException:  # noqa: S110  the parent sees no answer and draws itself
        pass
    finally:
        os._exit(0)


class Plotter:
    """The child process that draws one outcome's figures (module docstring)."""

    def __init__(self, pid: int, jobs: int, answers: int) -> None:
        self._pid: int | None = pid
        self._jobs: int | None = jobs
        self._answers: int | None = answers
        self._job: tuple | None = None

    @classmethod
    def start(cls) -> Plotter | None:
        """Fork the child (it imports matplotlib at once); None where drawing in-process is as fast (one core)
        or the only way (no ``fork``)."""
        if not hasattr(os, "fork") or _cpus() < 2:
            return None
        jobs_r, jobs_w = os.pipe()
        answers_r, answers_w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(jobs_w)
            os.close(answers_r)
            _child(jobs_r, answers_w)
        os.close(jobs_r)
        os.close(answers_w)
        return cls(pid, jobs_w, answers_r)

    def draw(self, outcome: ScenarioOutcome, directory: Path) -> None:
        """Hand the child the figures of ``outcome`` to draw into ``directory``; returns at once."""
        self._job = (outcome, Path(directory))
        if self._jobs is None:
            return
        try:
            _write_all(self._jobs, pickle.dumps(self._job, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:  # the child is gone: wait() draws here
            pass
        finally:
            os.close(self._jobs)
            self._jobs = None

    def wait(self) -> list[Path]:
        """The paths of the figures :meth:`draw` asked for, once drawn (by the child, or here if it could not)."""
        if self._job is None:
            raise RuntimeError("Plotter.wait before draw")
        answer = _read_all(self._answers) if self._answers is not None else b""
        self.close()
        if answer:
            kind, value = pickle.loads(answer)
            if kind == "error":
                raise value
            return value
        from harness.report.plots import plot_outcome  # no answer: the child died; the same figures, here

        return plot_outcome(*self._job)

    def close(self) -> None:
        """End the child (killed if it still runs) and release the pipes; safe to call more than once."""
        for fd in (self._jobs, self._answers):
            if fd is not None:
                os.close(fd)
        self._jobs = self._answers = None
        if self._pid is not None:
            try:
                os.kill(self._pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                os.waitpid(self._pid, 0)
            except ChildProcessError:
                pass
            self._pid = None
