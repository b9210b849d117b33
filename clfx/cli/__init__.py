"""The ``clfx`` command line. It parses, builds the configuration (:func:`clfx.config.load_config`, flags on
top), and calls the library: :meth:`clfx.job.Job.from_config`, :func:`clfx.cluster.run_job`,
:class:`clfx.pipeline.FrameProcessor`. One module per command group:

* :mod:`clfx.cli.process` - ``process`` and ``farm`` (frames and sequences, local or on a cluster);
* :mod:`clfx.cli.scene` - ``demo``, ``reference`` and ``graph`` (the built-in scene);
* :mod:`clfx.cli.tune` - ``tune`` (the live page);
* :mod:`clfx.cli.inspect` - ``devices``, ``info``, ``ocio``, ``settings``, ``config``;
* :mod:`clfx.cli.options` - the shared options and the flags layer; :mod:`clfx.cli.report` - progress and
  the run's last line.

Exit codes: 0 ok; 1 failed (bad input, unreadable file, I/O); 2 usage (bad flag or setting); 3 some frames
skipped (missing input, --skip-missing); 4 no usable OpenCL device; 5 device error (kernel build failure, out of
memory, OpenCL error); 130 interrupted (SIGINT, Ctrl-C); 143 stopped by SIGTERM. After 130/143 every file
under its final name is complete and no temporary is left.
Errors are one line on stderr (``-v`` adds the traceback); logs go to stderr, never stdout.
"""
from __future__ import annotations

import logging
import sys
import traceback

import click
import cloup

from clfx import __version__
from clfx.errors import (
    EXIT_FAILED,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    ClfxError,
    Interrupted,
    exit_code_for,
    one_line,
    printable,
)

EXIT_CODES_HELP = (
    "Exit codes: 0 ok, 1 failed (input or I/O), 2 usage, 3 some frames skipped (missing input), "
    "4 no usable OpenCL device, 5 device error (kernel build, out of memory), 130 interrupted (Ctrl-C), "
    "143 stopped by SIGTERM."
)


class _PrintableFormatter(logging.Formatter):
    """Log lines with control characters escaped: the message is one line whatever it holds (a newline in a file
    name cannot forge a log line, an escape sequence never reaches the terminal); only a -v traceback below it
    keeps its own lines."""

    def formatMessage(self, record: logging.LogRecord) -> str:  # noqa: N802 - logging's name
        record.message = printable(record.message)
        return super().formatMessage(record)

    def formatException(self, ei) -> str:  # noqa: N802 - logging's name
        return "\n".join(printable(line) for line in super().formatException(ei).split("\n"))


class _OwnOptionsFirst(cloup.Command):
    """A command whose own options (those in no named group: ``-o``, ``--size``, ``--plain``...) come first in its
    --help, before the generated settings sections, instead of last as cloup's "Other options" do."""

    def format_params(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        formatter = cloup.formatting.ensure_is_cloup_formatter(formatter)
        sections = []
        arguments = self.get_arguments_help_section(ctx)
        if arguments:
            sections.append(arguments)
        own = self.get_default_option_group(ctx, is_the_only_visible_option_group=True)
        own.title = f"Options of clfx {self.name}"
        groups = [self.make_option_group_help_section(g, ctx) for g in self.option_groups if not g.hidden]
        sections += [self.make_option_group_help_section(own, ctx)] + groups
        formatter.write_many_sections(sections, aligned=self.must_align_option_groups(ctx))


@cloup.group(help="clfx: GPU post-processing of rendered frames (OpenCL). " + EXIT_CODES_HELP)
@click.version_option(__version__, prog_name="clfx")
@click.option("-v", "--verbose", count=True, help="more detail (-vv for debug); errors show tracebacks")
@click.option("-q", "--quiet", is_flag=True, help="only warnings and errors")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    level = logging.WARNING if quiet else (logging.DEBUG if verbose > 1 else logging.INFO)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_PrintableFormatter("clfx: %(message)s"))
    logging.basicConfig(level=level, handlers=[handler], force=True)
    # a library's Python warning (numpy's RuntimeWarning...) is not clfx's message: only with -vv, as debug
    logging.captureWarnings(True)
    logging.getLogger("py.warnings").setLevel(logging.DEBUG if verbose > 1 else logging.CRITICAL)
    # Dask's own INFO lines (scheduler and worker life) only with -vv
    logging.getLogger("distributed").setLevel(level if verbose > 1 else max(level, logging.WARNING))
    ctx.obj = {"verbose": verbose}


cli.command_class = _OwnOptionsFirst  # every subcommand

#: the sections of ``clfx --help``, by what a user is doing (each command names its own)
PROCESSING = cloup.Section("Process frames")
DEMO = cloup.Section("The demo scene")
LOOKING = cloup.Section("Look before running")
for _section in (PROCESSING, DEMO, LOOKING):
    cli.add_section(_section)


def _install_signal_handlers() -> None:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread: the run stops cleanly (no new frame,
    no partial file, temporaries removed) and exits 130 / 143."""
    def handler(signum, _frame):
        name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT"
        raise Interrupted(name, EXIT_SIGTERM if signum == signal.SIGTERM else EXIT_SIGINT)

    if threading.current_thread() is threading.main_thread():  # only the main thread may set handlers
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


def _is_verbosity(arg: str) -> bool:
    return arg in ("-q", "--quiet", "--verbose") or (arg.startswith("-v") and len(arg) > 1 and set(arg[1:]) == {"v"})


def hoist_verbosity(argv: list[str]) -> list[str]:
    """``-q``/``-v``/``-vv`` (and the long forms) are options of ``clfx`` itself; a user types them anywhere
    (``clfx process ... -q``), so they move before the subcommand. Nothing after ``--`` moves, and no
    subcommand has an option of these names (a test pins that)."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    flags = [a for a in argv[:end] if _is_verbosity(a)]
    rest = [a for a in argv[:end] if not _is_verbosity(a)]
    return flags + rest + argv[end:]


def _fail(exc: BaseException, verbose: bool) -> int:
    """Print a failure as clfx does (one line, its detail below; -v: the traceback) and return its exit code."""
    if isinstance(exc, Interrupted):
        removed = remove_live_temporaries()
        click.echo(f"clfx: {exc}; files under their final names are complete"
                   f"{f', {removed} temporaries removed' if removed else ''}", err=True)
        return exc.exit_code
    if isinstance(exc, click.exceptions.Abort):
        click.echo("clfx: aborted", err=True)
        return EXIT_FAILED
    if isinstance(exc, click.ClickException):
        exc.show()
        return exc.exit_code
    if verbose:
        traceback.print_exc()
    if isinstance(exc, ClfxError):
        # one line, always (a kernel build log keeps its lines under -v); then its detail, line by line
        click.echo(f"clfx: error: {exc if verbose else one_line(exc)}", err=True)
        for line in str(getattr(exc, "detail", "") or "").splitlines():
            click.echo(f"  {printable(line)}", err=True)
        return exc.exit_code
    click.echo(f"clfx: error: {type(exc).__name__}: {one_line(exc)}", err=True)
    return exit_code_for(exc)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``clfx`` console script."""
    argv = hoist_verbosity(sys.argv[1:] if argv is None else argv)
    verbose = any(_is_verbosity(a) and a not in ("-q", "--quiet") for a in argv)
    _install_signal_handlers()
    try:
        cli.main(args=argv, prog_name="clfx", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - every failure ends as one line and its exit code
        sys.exit(_fail(exc, verbose))
    except Interrupted as exc:
        sys.exit(_fail(exc, verbose))
    sys.exit(0)


# the commands register themselves on `cli` (imported last: they import it), listed by what a user is doing
from clfx.cli import inspect, lens, process, scene, shot, tune  # noqa: E402
from clfx.cli.report import run_summary  # noqa: E402

__all__ = ["DEMO", "EXIT_CODES_HELP", "LOOKING", "PROCESSING", "cli", "hoist_verbosity", "inspect", "lens", "main", "process",
           "run_summary", "scene", "shot", "tune"]
import signal
import threading

from clfx.files import remove_live_temporaries
