"""``python -m harness`` and the ``harness`` console script.

Signals are handled from the first line, so an interruption during start-up (the imports
of numpy, pydantic...) also ends with one line and exit 130/143.
"""
import sys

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


if __name__ == "__main__":
    sys.exit(main())
