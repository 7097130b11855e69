"""``python -m fabkit`` runs the command line."""

import sys

# the SIGTERM handler goes in before the heavy imports, so a SIGTERM at any point unwinds;
# main() forks the supervisor, and the run (its child) starts the watchdog
from fabkit.run import signals

signals.install()

try:
    from fabkit.run.cli import main
except KeyboardInterrupt:
    print("error: interrupted before the run started; nothing was written",  # noqa: T201
          file=sys.stderr)
    sys.exit(130)

try:
    code = main()
except KeyboardInterrupt:  # a signal that landed while main was already reporting one
    code = 130
sys.exit(code)
