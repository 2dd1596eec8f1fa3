"""The program ``cubli-mj`` (also ``python -m cubli_mj``).

SIGINT and SIGTERM are taken over (:mod:`cubli_mj.interrupts`) before the command line and its libraries are
imported, so that a signal at any moment from here on, the start-up included, ends the command with one line
and exit status 130 / 143; only the interpreter's own start-up, before this module runs, is Python's.
"""

import sys

from cubli_mj import interrupts


def main() -> int:
    interrupts.take_over()
    try:
        with interrupts.held():  # the command line's modules imported: a signal meanwhile is handled after it
            from cubli_mj.cli import main as command_line
        return command_line()
    except BaseException as exc:  # a signal before the command line handles them itself: nothing was written
        interrupt = interrupts.cause(exc)
        interrupts.end_quietly()
        if interrupt is None:
            raise
        status = interrupts.report(interrupt.signum)
        interrupts.exit_with(status)
        return status


if __name__ == "__main__":
    sys.exit(main())
