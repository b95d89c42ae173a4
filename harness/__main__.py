"""``python -m harness`` and the ``harness`` console script.

Signals are handled from the first line, so an interruption during start-up (the imports
of numpy, pydantic...) also ends with one line and exit 130/143.

The process leaves without the interpreter's teardown (:func:`leave`): freeing a long run's arrays
and numba's compiler one by one took 1.5-1.8 s of a 9 s ``harness run`` of a 900 s JSBSim flight
(issue 25), for nothing the process needs once its files are written and closed.
"""
import sys
from typing import NoReturn

from harness.interrupt import Interrupted, message, signals_raise


def main() -> int:
    """Run the command line with SIGINT/SIGTERM raising from the first line; returns the exit code."""
    try:
        with signals_raise():
            from harness.cli.main import main as cli_main

            return cli_main()
    except (Interrupted, KeyboardInterrupt) as exc:
        line, code = message(exc)
        print(line, file=sys.stderr)
        return code


def leave(code: int) -> NoReturn:
    """End the process with ``code`` as :func:`sys.exit` would, less the interpreter's teardown.

    What the teardown does that anything relies on is done first: the exit handlers run (``atexit``:
    multiprocessing's, logging's, the JSBSim plants' shared aircraft copy removed) and the standard
    streams flushed. Where another thread that is not a daemon still runs (the teardown would wait for
    it), or Python has no way to run the handlers, it is :func:`sys.exit` itself."""
    import atexit  # here, not above: the first lines reach signals_raise as soon as they can
    import os
    import threading

    run_handlers = getattr(atexit, "_run_exitfuncs", None)
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    if run_handlers is None or others:
        sys.exit(code)
    run_handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone (main has reported it) or a stream closed
            pass
    os._exit(code)


def run() -> NoReturn:
    """The console script: :func:`main`, then :func:`leave` with its exit code."""
    leave(main())


if __name__ == "__main__":
    run()
