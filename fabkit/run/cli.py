"""The ``fabkit`` command.

Exit codes: 0 ok, 2 bad input (one ``error: …`` line on stderr, no traceback),
1 internal error (traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import traceback
from collections.abc import Sequence
from typing import Any

from fabkit import __version__
from fabkit._util.jsonable import to_jsonable
from fabkit.errors import FabkitError
from fabkit.run import signals

__all__ = ["main"]

#: longest ``error:`` line the command prints (characters)
MAX_ERROR = 300


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of printing usage and exiting."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _common(p: argparse.ArgumentParser, out: bool = True, out_default: str = "") -> None:
    if out:
        p.add_argument("--out", default=None, metavar="DIR",
                       help="output folder, created with its parents; untouched if the run "
                            f"fails (default: {out_default or 'named after the input'})")
        p.add_argument("--wait", action="store_true",
                       help="wait while another fabkit run writes into the same --out "
                            "(default: exit 2 at once)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fabkit", description="From a freeform design to parts a workshop can make.")
    p.add_argument("--version", action="version", version=f"fabkit {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    info = sub.add_parser("info", help="counts, bounds, units and curvature of a mesh")
    info.add_argument("mesh", help="mesh (OBJ, STL, PLY, OFF, GLB), CAD surface (STEP, IGES, "
                      "BREP, 3dm) or builtin:NAME")
    info.add_argument("--units", default="mm", choices=["mm", "cm", "m", "in"],
                      help="length unit of the file (default: %(default)s)")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _common(info, out=False)

    from fabkit.run import commands
    commands.register(sub, _common)
    _register_plugins(sub)
    return p


def _register_plugins(sub: Any) -> None:
    """Sub-commands of packages above this layer (``fabkit studio``) and of other
    distributions: entry points of group ``fabkit.commands``, each a
    ``register(sub, common)`` function. Loaded by name, so the run layer imports
    nothing above it."""
    from importlib.metadata import entry_points
    for ep in sorted(entry_points(group="fabkit.commands"), key=lambda e: e.name):
        ep.load()(sub, _common)


def load_surface(spec: str, units: str = "mm", width: float | None = None) -> Any:
    """A mesh or CAD file path, or ``builtin:NAME[:RES]`` (see ``geometry.builtin.from_spec``).

    ``width`` (the panel width) sets the tessellation of CAD files (STEP, IGES, BREP, 3dm).
    """
    if not spec.startswith("builtin:"):
        from fabkit.geometry.surface import Surface
        return Surface.load(spec, units=units, width=width, repair=True)  # reoriented
    from fabkit.geometry.builtin import from_spec
    return from_spec(spec, units)


def surface_info(surface: Any) -> dict[str, Any]:
    """The facts ``fabkit info`` prints, as a dict."""
    b = surface.bounds
    out: dict[str, Any] = {
        "name": surface.name, "units": surface.units,
        "vertices": surface.n_vertices, "faces": surface.n_faces,
        "edges": len(surface.edges_unique),
        "boundary_loops": len(surface.boundary_loops),
        "bounds_min": b[0].tolist(), "bounds_max": b[1].tolist(),
        "diagonal": surface.diagonal, "area": surface.area,
        "mean_edge_length": surface.mean_edge_length,
    }
    summary = surface.curvature().summary(exclude_boundary=True).to_dict()
    summary.pop("units", None)
    summary["curvature_vertices"] = summary.pop("n_vertices")
    out.update(summary)
    return out


def _cmd_info(args: argparse.Namespace) -> int:
    s = load_surface(args.mesh, args.units)
    info = surface_info(s)
    if args.json:
        print(json.dumps(to_jsonable(info), indent=2, default=str))  # noqa: T201
    elif not args.quiet:
        from rich.console import Console
        from rich.table import Table
        t = Table(title=f"{info['name']} ({info['units']})", show_header=False)
        for k, v in info.items():
            t.add_row(k, _fmt(v))
        Console().print(t)
    return 0


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _was_interrupted(exc: BaseException) -> bool:
    """A KeyboardInterrupt (or SIGTERM) may surface wrapped, e.g. as an ImportError raised
    by an extension module whose initialisation it interrupted."""
    if signals.terminated():
        return True
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def _plain_warnings() -> None:
    """Python warnings reach the user as one ``warning: …`` line each (once), never
    with the source line that raised them (``--debug`` keeps Python's format)."""
    import warnings
    seen: set[str] = set()

    def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None,
             line: Any = None) -> None:
        text = " ".join(str(message).split())
        if text in seen:
            return
        seen.add(text)
        print(f"warning: {text}", file=sys.stderr)  # noqa: T201

    warnings.showwarning = show


#: commands that write no output folder
_NO_OUT = ("info", "check", "list")


def _interrupted(argv: Sequence[str]) -> str:
    """The line for an interrupt: only a command with an output folder speaks of it,
    and says whether its new files are in place (the signal came during or after the
    commit) or it was left as it was."""
    from fabkit._util.fileio import InterruptedAfterCommit, completed_last
    cmd = next((a for a in argv if not a.startswith("-")), "")
    if cmd in _NO_OUT:
        return "error: interrupted"
    if completed_last():
        return InterruptedAfterCommit.LINE
    return "error: interrupted; the output folder was left as it was"


def _say_interrupted(argv: Sequence[str]) -> None:
    """Print the interrupt line in one write, then tell the supervisor it was said
    (so it is neither cut by the supervisor's kill nor said twice)."""
    signals.mark_reported(notify=False)  # the watchdog of this process stays silent
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.write(_interrupted(argv) + "\n")
        sys.stderr.flush()
    signals.mark_reported()


def _exit_now(code: int) -> None:
    """Flush the standard streams and end the process without freeing anything."""
    import os
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    as_program = argv is None  # the process is the fabkit program, not a library caller
    if as_program:
        # the work runs in a child process; this one stays idle to honour SIGTERM within
        # a second even while the child sits in a compiled call holding the GIL
        from fabkit._util.supervise import supervise
        code = supervise()
        if code is not None:
            _exit_now(code)
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    signals.install(watchdog=as_program)
    from fabkit._util.stop import clear_stop
    clear_stop()
    signals.reset()
    from fabkit._util.fileio import forget_completed
    forget_completed()
    if not debug:
        _plain_warnings()
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        if getattr(args, "wait", False):
            from fabkit._util.fileio import set_lock_wait
            set_lock_wait(True)
        if args.command == "info":
            return _cmd_info(args)
        return int(args.func(args))
    except BrokenPipeError:
        # the reader went away (``fabkit ... | head``): that is not an error; point stdout
        # at /dev/null so the interpreter's final flush does not raise again
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except _UsageError as exc:
        print(f"error: {str(exc)[:MAX_ERROR]} (see fabkit --help)", file=sys.stderr)  # noqa: T201
        return 2
    except FabkitError as exc:
        msg = " ".join(str(exc).split())
        if len(msg) > MAX_ERROR:  # a 20 MB value must not make a 20 MB error line
            msg = msg[: MAX_ERROR - 1] + "…"
        print(f"error: {msg}", file=sys.stderr)  # noqa: T201
        if debug:
            traceback.print_exc()
        return 2
    except MemoryError:
        print("error: out of memory; make the job smaller (a larger pattern.width, fewer "  # noqa: T201
              "faces or generator rows/cols) or lower the limits in fabkit.settings",
              file=sys.stderr)
        if as_program:
            # the staging is already gone (removed while the error unwound); freeing the
            # millions of objects still held by the traceback's frames can take minutes
            # of CPU in C, deaf to SIGTERM: end the process now
            _exit_now(2)
        return 2
    except RecursionError:
        print("error: the input is nested too deeply to read (a TOML, SVG or FOLD file "  # noqa: T201
              "with thousands of nested levels); flatten it", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _say_interrupted(argv)
        return 130
    except Exception as exc:
        if _was_interrupted(exc):
            _say_interrupted(argv)
            return 130
        if debug:
            traceback.print_exc()
        text = str(exc)[:MAX_ERROR]
        print(f"internal error: {type(exc).__name__}: {text} (rerun with --debug for the "  # noqa: T201
              "traceback and report it)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
