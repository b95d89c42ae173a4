"""A run's figures drawn in child processes, beside the parent's own work (issue 25: drawing both figures of a
long JSBSim run, with matplotlib's import, takes about 1.5 s, longer than the rest of the run's output).

:meth:`Plotter.start` forks one child per figure (:data:`~harness.report.plots.FIGURES`) before the flight; while
the parent flies, each imports matplotlib and the figures' module, then waits on a pipe. :meth:`Plotter.draw`
hands every child the outcome and the (staging) directory (a pickle: about 20 ms for a 900 s run), and the parent
writes the time series while they draw, each its own figure: on two cores the three finish in about half the time
one process takes for all of it. :meth:`Plotter.wait` returns the figures' paths, or raises a child's exception as
drawing in-process would. A child that cannot be reached or dies (or a machine without ``fork``, or with one core:
:meth:`start` then gives None) is replaced by drawing its figure in the parent, so the result is the same either
way.

The children never outlive the parent's use of them: :meth:`close` (the caller's ``finally``) kills any still
running, so an error or a signal in the parent leaves no process drawing into a staging directory being removed.
A child takes SIGINT/SIGTERM with the default action (a Ctrl-C reaches the whole process group; the parent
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

__all__ = ["Plotter", "cpus"]


def cpus() -> int:
    """The cores this process may run on."""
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


def _child(figure: str, jobs: int, answers: int) -> None:
    """A child's life: import, wait for one job, draw ``figure``, answer; never returns."""
    try:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_DFL)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401  (imported now, while the parent flies)

        from harness.report.plots import plot_figure

        job = _read_all(jobs)
        if job:  # empty: the parent closed the pipe without a job (no plots after all, or an error)
            outcome, directory = pickle.loads(job)
            try:
                answer = pickle.dumps(("ok", plot_figure(outcome, directory, figure)))
            except Exception as exc:  # the parent raises it, as drawing in-process would
                try:
                    answer = pickle.dumps(("error", exc))
                except Exception:
                    answer = pickle.dumps(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
            _write_all(answers, answer)
    except BaseException:  # noqa: S110  the parent sees no answer and draws the figure itself
        pass
    finally:
        os._exit(0)


class _Child:
    """One figure's child: its pid and the two ends of its pipes the parent keeps."""

    def __init__(self, figure: str, siblings: list[_Child]) -> None:
        jobs_r, jobs_w = os.pipe()
        answers_r, answers_w = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            for fd in (jobs_r, jobs_w, answers_r, answers_w):
                os.close(fd)
            raise
        if pid == 0:
            os.close(jobs_w)
            os.close(answers_r)
            for fd in (fd for c in siblings for fd in (c.jobs, c.answers) if fd is not None):
                os.close(fd)  # a sibling's job pipe held open here would never give it its end of file
            _child(figure, jobs_r, answers_w)
        os.close(jobs_r)
        os.close(answers_w)
        self.figure = figure
        self.pid: int | None = pid
        self.jobs: int | None = jobs_w
        self.answers: int | None = answers_r

    def send(self, job: bytes) -> None:
        if self.jobs is None:
            return
        try:
            _write_all(self.jobs, job)
        except OSError:  # the child is gone: wait() draws its figure here
            pass
        finally:
            os.close(self.jobs)
            self.jobs = None

    def answer(self) -> bytes:
        return _read_all(self.answers) if self.answers is not None else b""

    def close(self) -> None:
        for fd in (self.jobs, self.answers):
            if fd is not None:
                os.close(fd)
        self.jobs = self.answers = None
        if self.pid is not None:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            try:
                os.waitpid(self.pid, 0)
            except ChildProcessError:
                pass
            self.pid = None


class Plotter:
    """The children that draw one outcome's figures, one each (module docstring)."""

    def __init__(self, children: list[_Child]) -> None:
        self._children = children
        self._job: tuple[ScenarioOutcome, Path] | None = None

    @property
    def pids(self) -> list[int]:
        """The children still running, by pid."""
        return [c.pid for c in self._children if c.pid is not None]

    @classmethod
    def start(cls) -> Plotter | None:
        """Fork the children (each imports matplotlib at once); None where drawing in-process is as fast (one
        core) or the only way (no ``fork``)."""
        if not hasattr(os, "fork") or cpus() < 2:
            return None
        from harness.report.plots import FIGURES

        children: list[_Child] = []
        try:
            for figure in FIGURES:
                children.append(_Child(figure, children))
        except OSError:  # out of processes or descriptors: the ones forked draw, the parent the rest
            pass
        return cls(children)

    def draw(self, outcome: ScenarioOutcome, directory: Path) -> None:
        """Hand the children the figures of ``outcome`` to draw into ``directory``; returns at once."""
        self._job = (outcome, Path(directory))
        job = pickle.dumps(self._job, protocol=pickle.HIGHEST_PROTOCOL)
        for c in self._children:
            c.send(job)

    def wait(self) -> list[Path]:
        """The paths of the figures :meth:`draw` asked for, in :data:`~harness.report.plots.FIGURES` order, once
        drawn (by the children, or here for any that could not)."""
        if self._job is None:
            raise RuntimeError("Plotter.wait before draw")
        from harness.report.plots import FIGURES, plot_figure

        drawn: dict[str, Path | None] = {}
        error: BaseException | None = None
        for c in self._children:
            answer = c.answer()
            c.close()
            if answer:
                kind, value = pickle.loads(answer)
                if kind == "error":
                    error = error or value
                else:
                    drawn[c.figure] = value
        self.close()
        if error is not None:
            raise error
        outcome, directory = self._job
        paths = [drawn[f] if f in drawn else plot_figure(outcome, directory, f) for f in FIGURES]  # a dead child's
        return [p for p in paths if p is not None]

    def close(self) -> None:
        """End the children (killed if still running) and release the pipes; safe to call more than once."""
        for c in self._children:
            c.close()
