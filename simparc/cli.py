"""The ``simparc`` command line. Heavy modules (numpy, the kernel, matplotlib) are imported
inside the commands that need them, so ``simparc --help`` and ``simparc validate`` start fast."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import click

from .clikit import EXIT_PEER, EXIT_USER, cosim_options, fail, load_model, no_huge_page_hint, parse_window, set_option, stop_word, stopped
from .cosim.cli import cosim as cosim_group


class _Commands(click.Group):
    """The command group: an interrupt that a command does not handle itself (while a file is
    read or validated, say) ends it with one line and 130 or 143, never click's ``Aborted!``."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as exc:
            stopped(exc)
        except click.UsageError as exc:  # a bad option or argument of a command: one line, exit 2
            where = exc.ctx.command_path if exc.ctx is not None else "simparc"
            click.echo(f"error: {exc.format_message()} (see {where} --help)", err=True)
            sys.exit(EXIT_USER)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="simparc")
def main() -> None:
    """Simulate multiprocessor controllers: CPUs, interrupts, buses and devices on one virtual clock."""
    import signal
    import threading

    no_huge_page_hint()
    if threading.current_thread() is threading.main_thread():
        # Ctrl-C and SIGTERM unwind as a UserInterrupt, so temporary output folders are removed
        # on the way out, and a KeyboardInterrupt raised by task code is told apart (a fault)
        signal.signal(signal.SIGINT, _interrupt)
        signal.signal(signal.SIGTERM, _interrupt)


def _hold_on_exit() -> None:
    """Ignore Ctrl-C and SIGTERM from now on (the command's work is done and said: the process
    only exits), when ``simparc`` is the program (not a command run in another's process)."""
    import signal
    import threading

    program = Path(sys.argv[0]).stem if sys.argv and sys.argv[0] else ""
    if threading.current_thread() is threading.main_thread() and program in ("simparc", "cli", "__main__"):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _interrupt(signum: int, _frame: Any) -> None:
    from .errors import UserInterrupt

    raise UserInterrupt(signum)


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@set_option
def validate(file: str, overrides: tuple[str, ...]) -> None:
    """Check an architecture file; print what it contains and any warnings."""
    from .config import warnings_for

    m = load_model(file, overrides)
    click.echo(
        f"{file}: ok — {len(m.cpus)} cpu(s), {len(m.tasks)} task(s), {len(m.interrupts)} interrupt(s), "
        f"{len(m.buses)} bus(es), {len(m.messages)} message(s), duration {m.duration / 1e9:g} s"
    )
    for w in warnings_for(m):
        click.echo(f"warning: {w}", err=True)


@main.command()
def schema() -> None:
    """Print the JSON Schema of architecture files (for editor completion)."""
    from .config import Architecture

    doc = Architecture.model_json_schema(by_alias=True)
    doc["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    doc["title"] = "simparc architecture"
    click.echo(json.dumps(doc, indent=2))


def _simulate(m: Any, show_progress: bool, cosim: Any = None, record: str = "all", max_bytes: int | None = None) -> Any:
    import simparc

    if not show_progress:
        return simparc.simulate(m, cosim=cosim, record=record, max_bytes=max_bytes)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    started = time.monotonic()
    state: dict[str, Any] = {}

    def progress(frac: float) -> None:
        if "bar" not in state:
            if time.monotonic() - started < 0.5:
                return
            bar = Progress(
                TextColumn("simulating"),
                BarColumn(),
                TextColumn("{task.percentage:>3.0f}%"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                transient=True,
            )
            bar.start()
            state["bar"] = bar
            state["id"] = bar.add_task("sim", total=1.0)
        state["bar"].update(state["id"], completed=frac)

    try:
        return simparc.simulate(m, progress=progress, cosim=cosim, record=record, max_bytes=max_bytes)
    finally:
        if "bar" in state:
            state["bar"].stop()


def _memory_limit(text: str | None) -> int | None:
    """``--max-memory`` in bytes (``None``: no limit); a bad value is a usage error (exit 2)."""
    from .budget import default_limit
    from .units import parse_quantity

    if text is None:
        return default_limit()
    if text.strip().lower() == "none":
        return None
    try:
        n = parse_quantity(text, "size")
    except ValueError as exc:
        fail(ValueError(f"--max-memory: {exc}"))
    if n <= 0:
        fail(ValueError("--max-memory: must be positive (or 'none')"))
    return int(n)


def _check_budget(m: Any, record: str, limit: int | None, given: str | None, what: str = "the run", advice: str | None = None) -> None:
    """Refuse, before it starts, a run estimated to record more than ``limit`` bytes (``what``
    names it in the message, ``advice`` says what to change; by default the budget's advice for
    the largest table)."""
    from .budget import ADVICE, estimate, human_bytes

    if limit is None:
        return
    b = estimate(m, record)
    if b.total > limit:
        source = f"--max-memory {given}" if given else f"--max-memory (default: half this machine's memory, {human_bytes(limit)})"
        fail(ValueError(f"{what} would record {b.describe()}: more than {source}; use {advice or ADVICE[b.largest]}, or --max-memory none"))


#: the --max-memory option of the commands that simulate
max_memory_option = click.option(
    "--max-memory",
    default=None,
    metavar="SIZE",
    help="Refuse a run estimated to record more than SIZE (e.g. '4 GB'; 'none': no limit; default: half the machine's memory).",
)


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", type=click.Path(file_okay=False), default=None, help="Output folder (default: out/<name>).")
@click.option("--json", "as_json", is_flag=True, help="Print summary.json to stdout instead of tables.")
@click.option("--seed", type=int, default=None, help="Run seed (overrides the file's).")
@click.option("--no-plots", is_flag=True, help="Skip PNG plots.")
@click.option("--window", default=None, metavar="START:END", help="Gantt and trace.json window, e.g. 0:100ms (trace: whole run).")
@click.option("--ideal", is_flag=True, help="Also run the ideal loop (no computer in between) and compare.")
@click.option("--cosim", type=click.Choice(["zenoh"]), default=None, help="Co-simulate: the plant and 'zenoh://' tasks run on other nodes.")
@click.option("--local-plant", is_flag=True, help="With --cosim: keep the plant in this process (only 'zenoh://' tasks are remote).")
@click.option("--timeout", default=10.0, show_default=True, metavar="SECONDS", help="With --cosim: how long a peer may take to answer.")
@click.option("--no-telemetry", is_flag=True, help="With --cosim: do not publish live telemetry.")
@click.option("--force", is_flag=True, help="Replace the output folder even if simparc did not make it.")
@click.option(
    "--record",
    type=click.Choice(["all", "jobs", "none"]),
    default="all",
    show_default=True,
    help="What the run keeps: all; jobs (no execution slices: no trace.json, gantt.png); none (no job rows either: no jobs.csv, no p99).",
)
@max_memory_option
@cosim_options
@set_option
def run(
    file: str,
    out: str | None,
    as_json: bool,
    seed: int | None,
    no_plots: bool,
    window: str | None,
    ideal: bool,
    cosim: str | None,
    local_plant: bool,
    timeout: float,
    no_telemetry: bool,
    force: bool,
    record: str,
    max_memory: str | None,
    connect: tuple[str, ...],
    listen: tuple[str, ...],
    run_id: str,
    zenoh_config: str | None,
    overrides: tuple[str, ...],
) -> None:
    """Simulate FILE; write summary.json, jobs.csv, messages.csv, trace.json and plots.

    Exit status 2 for a mistake in the input or a fault of the task code or the plant during
    the run, 3 when a co-simulation peer or an FMU fails (for run-time faults what was simulated until
    then is written, marked incomplete in summary.json).
    """
    win = parse_window(window)
    limit = _memory_limit(max_memory)
    read: list[Path] = []  # the data files the model reads (samples files)
    m = load_model(file, overrides, seed, read)
    if win is not None and win[0] >= m.duration:
        from .units import human_ns

        fail(ValueError(f"--window {window!r}: starts at or after the end of the run ({human_ns(m.duration)}): it would show nothing"))
    _check_budget(m, record, limit, max_memory)
    if win is not None and record != "all":
        click.echo(f"note: --window narrows trace.json and gantt.png, which --record {record} does not write: it changes nothing", err=True)
    from .errors import PeerError, SimparcError
    from .output.files import not_recorded, summary_json, write_run
    from .output.folder import check_target

    folder = _output_folder(out, m.name, "name")
    try:
        from .digest import model_code_files

        # never replaced, even with --force: the file, its code, the data files it reads
        inputs = [Path(file), *model_code_files(m).values(), *read]
        check_target(folder, force, inputs)  # refused before the run, not after it
    except SimparcError as exc:
        fail(exc)

    options = None
    if cosim is not None:
        from .cosim.protocol import CosimOptions
        from .cosim.run import check_cosim

        try:
            options = CosimOptions(connect, listen, run_id, timeout, local_plant, zenoh_config, not no_telemetry)
            check_cosim(m, options)
        except ValueError as exc:
            fail(exc)
    stderr_tty = sys.stderr.isatty()
    t0 = time.perf_counter()
    # with --json, stdout holds only the summary: what task code prints goes to stderr
    quiet = contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext()
    try:
        with quiet:
            result = _simulate(m, show_progress=stderr_tty, cosim=options, record=record, max_bytes=limit)
    except KeyboardInterrupt as exc:
        stopped(exc)
    except PeerError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(EXIT_PEER)
    except SimparcError as exc:
        fail(exc)
    wall = time.perf_counter() - t0
    if ideal and "incomplete" not in result.extra:  # a run stopped early has nothing to compare
        if m.plant is None:
            fail(ValueError("--ideal needs a plant (the file has no 'plant' section)"))
        from .ideal import simulate_ideal

        try:
            with contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext():
                ir = simulate_ideal(m, seed)
        except SimparcError as exc:
            fail(exc)
        except KeyboardInterrupt as exc:
            stopped(exc)
        result.extra["ideal"] = ir.control
        result.extra["ideal_timeseries"] = ir.timeseries
        result.__dict__.pop("summary", None)
    if "trace.json" not in not_recorded(result):
        from .output.trace import TRACE_WARN_BYTES, trace_size, trace_size_bound

        # the bound needs no sorted slices: only a run that may reach the limit is estimated
        size = trace_size(result, win) if trace_size_bound(result) > TRACE_WARN_BYTES else 0
        if size > TRACE_WARN_BYTES:
            click.echo(
                f"warning: trace.json will take about {size / 1e9:.1f} GB; narrow it with --window START:END, or leave it out with --record jobs",
                err=True,
            )
    try:
        write_run(result, folder, plots=not no_plots, window=win, force=force, inputs=inputs)
    except SimparcError as exc:
        fail(exc)
    except KeyboardInterrupt as exc:
        stopped(exc)
    except OSError as exc:  # a full disk, a file size limit, a folder made read-only meanwhile
        fail(ValueError(f"output folder {folder}: could not be written ({exc.strerror or exc}); it is left as it was"))
    incomplete = result.extra.get("incomplete")
    try:  # the folder is in place: a stop from now on loses nothing, and says so
        skipped = {f: why for f, why in not_recorded(result).items() if f != "gantt.png" or not no_plots}
        if skipped:
            click.echo(f"note: --record {record}: not written: " + ", ".join(f"{f} ({why})" for f, why in skipped.items()), err=True)
        if as_json:
            click.echo(summary_json(result), nl=False)
        else:
            from .report import print_summary

            print_summary(result, folder, wall)
        _hold_on_exit()
    except KeyboardInterrupt as exc:
        stopped(exc, f"the outputs in {folder}/ are {'incomplete' if incomplete else 'complete'}")
    _stopped_early(result, f"outputs in {folder}/ are incomplete")


def _output_folder(out: str | None, default: str, what: str) -> Path:
    """The folder of ``-o`` (``out/<default>`` without it); an empty name is a usage error."""
    if out is None:
        return Path("out") / default
    if not out.strip():
        fail(ValueError(f"-o: an empty folder name (leave -o out for the default, out/<{what}>)"))
    return Path(out)


def _stopped_early(result: Any, consequence: str) -> None:
    """If the run stopped early (a fault of the task code, the plant or a peer): its error as
    one line on stderr, saying ``consequence``, and the exit (3 for a peer or an FMU, else 2)."""
    incomplete = result.extra.get("incomplete")
    if incomplete:
        peer = incomplete.get("kind", "peer") == "peer"  # else the reason names the instant itself
        when = f"run stopped at t = {incomplete['at']:.6f} s; " if peer else ""
        click.echo(f"error: {incomplete['reason']} ({when}{consequence})", err=True)
        sys.exit(EXIT_PEER if peer or incomplete.get("kind") == "fmu" else EXIT_USER)


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the comparison as JSON.")
@click.option("--seed", type=int, default=None, help="Seed of the simulation beside the bounds.")
@click.option("--no-sim", is_flag=True, help="Bounds only, without simulating.")
@max_memory_option
@set_option
def analyze(file: str, as_json: bool, seed: int | None, no_sim: bool, max_memory: str | None, overrides: tuple[str, ...]) -> None:
    """Analytic worst-case response times beside the simulated ones.

    Bounds count from the actual release (a message: its queuing), as the simulator does; the
    bounds from the nominal release are shown beside them (--json: bound_nominal_ns). Items the
    analysis cannot handle are marked not analysable, with the reason. Exit status 1 when a
    simulated value exceeds its bound (a bug in one of the two).
    """
    limit = _memory_limit(max_memory)
    m = load_model(file, overrides, seed)
    if not no_sim:  # the simulation beside the bounds keeps what a run keeps
        advice = "--no-sim (the bounds only), a shorter duration (--set duration=...)"
        _check_budget(m, "all", limit, max_memory, "the simulation beside the bounds", advice)
    import simparc

    from .analysis import analyze as do_analyze
    from .analysis import compare
    from .errors import SimparcError

    rep = do_analyze(m)
    if not no_sim:
        try:
            # task code's prints go to stderr, so that --json is the document alone
            with contextlib.redirect_stdout(sys.stderr) if as_json else contextlib.nullcontext():
                result = simparc.simulate(m, max_bytes=limit)
        except SimparcError as exc:
            fail(exc)
        _stopped_early(result, "the simulation beside the bounds stopped there: nothing is compared")
        compare(rep, result)
    if as_json:
        click.echo(json.dumps(rep.as_dict(), indent=2))
    else:
        from .report import print_analysis

        print_analysis(rep, m)
    if rep.violations:
        sys.exit(1)


@main.command()
@click.argument("study_file", metavar="STUDY", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", type=click.Path(file_okay=False), default=None, help="Output folder (default: out/<study name>).")
@click.option(
    "-j",
    "--jobs",
    type=int,
    default=None,
    help="Worker processes, at least 1 (default: the core count; at most 4 per core and one per run).",
)
@click.option("--dask", "dask_address", default=None, metavar="ADDRESS", help="Run on an existing Dask cluster, e.g. tcp://host:8786.")
@click.option("--force", is_flag=True, help="Write into the output folder even if simparc did not make it.")
@max_memory_option
def sweep(study_file: str, out: str | None, jobs: int | None, dask_address: str | None, force: bool, max_memory: str | None) -> None:
    """Run a study: every grid point and seed; resumes where an interrupted run stopped.

    Exit status 0 when every run succeeded, 1 when any run failed (its error is in results.csv
    and its run file), 2 for a mistake in the input, 130 when interrupted. The first Ctrl-C
    stops submitting and waits for the running runs (within one run's time per worker); a
    second one stops the workers at once. Finished runs are always kept.
    """
    from .errors import SimparcError
    from .study import WorkerPool, empty_metrics, load_study, run_study, worker_count, write_results

    if jobs is not None and jobs < 1:
        fail(ValueError(f"-j/--jobs must be at least 1, not {jobs}"))
    limit = _memory_limit(max_memory)

    def checking(n: int) -> None:
        if n >= 1000:  # a few ms a point: say what the wait is
            click.echo(f"checking {n:,} grid points...", err=True)

    try:
        study = load_study(study_file, checking)
    except SimparcError as exc:
        fail(exc)
    from .config import safe_file_name
    from .output.folder import ensure_folder

    folder = _output_folder(out, safe_file_name(Path(study_file).stem, "study"), "study name")
    try:
        ensure_folder(folder, "study", force, [Path(study_file), Path(study.architecture)])
    except SimparcError as exc:
        fail(exc)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("runs"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[failed]} failed"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        transient=True,
        disable=not sys.stderr.isatty(),
    )
    tid = bar.add_task("runs", total=len(study.runs), failed=0)

    def progress(done: int, failed: int, total: int) -> None:
        bar.update(tid, completed=done, failed=failed)

    if dask_address:
        try:
            from distributed import Client
        except ImportError:
            fail(ValueError("--dask needs the dask extra: pip install 'simparc[dask]'"))
        client = Client(dask_address)
        executor = client.get_executor()
        window = max(1, sum(client.nthreads().values()))
    else:
        client = None
        window = worker_count(jobs, len(study.runs))
        executor = WorkerPool(window)
    t0 = time.perf_counter()
    try:
        with bar:
            # each worker holds one run at a time: the limit is shared among them
            per_run = None if limit is None else limit // (1 if dask_address else window)
            outcome = run_study(
                study,
                folder,
                executor,
                progress,
                window=window,
                max_bytes=per_run,
                stopping=lambda n: click.echo(
                    f"stopping: {n} run(s) still running are finished and kept; Ctrl-C again stops them now", err=True
                ),
            )
    except KeyboardInterrupt as exc:  # before the runs started, or a third interrupt
        signum = int(getattr(exc, "signum", 2))
        kept = any((folder / "runs").glob("*.json"))
        where = f"finished runs are kept in {folder}/runs" if kept else "no run had finished"
        click.echo(f"{stop_word(128 + signum)}: {where}; the same command resumes", err=True)
        sys.exit(128 + signum)
    except SimparcError as exc:
        fail(exc)
    finally:
        if client is not None:
            executor.shutdown(wait=False)
            client.close()
        else:  # the workers are idle, finishing their one run, or killed; waiting avoids a race at exit
            executor.shutdown(wait=True, cancel_futures=True)
    if outcome.report.restarted:
        click.echo(f"restart: {outcome.report}", err=True)
    records = outcome.records
    if outcome.interrupted:
        kept = f"{len(records)} finished runs are kept in {folder}/runs" if records else "no run had finished"
        click.echo(f"{stop_word(128 + outcome.signum)}: {kept}; the same command resumes", err=True)
        sys.exit(128 + outcome.signum)
    try:
        files = write_results(study, records, folder)
        from .output.study_plots import study_report

        files += study_report(study, records, folder)
    except KeyboardInterrupt as exc:
        signum = int(getattr(exc, "signum", 2))
        click.echo(
            f"{stop_word(128 + signum)} while writing the results: the runs are kept in {folder}/runs; the same command writes them",
            err=True,
        )
        sys.exit(128 + signum)
    failed = sum(1 for r in records if r["error"])
    for metric, n in empty_metrics(study, records).items():
        click.echo(f"note: {metric} has no value in {n} of {len(records) - failed} successful runs (null in results.csv)", err=True)
    tables = "results.csv, results.parquet" if any(f.name == "results.parquet" for f in files) else "results.csv"
    plots = sum(1 for f in files if f.suffix == ".png")
    where = f"{tables}, {plots} plots and report.md in {folder}/"
    took = f"{time.perf_counter() - t0:.1f} s"
    if failed:
        click.echo(f"{len(records)} runs, {failed} failed (errors in the error column of results.csv and in runs/) in {took}; {where}")
        sys.exit(1)
    click.echo(f"{len(records)} runs (0 failed) in {took}; {where}")


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--vary", "path", required=True, metavar="PATH", help="The parameter searched, e.g. buses.link.propagation.")
@click.option("--metric", required=True, metavar="KEY", help="The summary metric of the criterion, e.g. control.growth.")
@click.option("--until", default=">= 1", show_default=True, metavar="'OP VALUE'", help="The run fails when METRIC OP VALUE holds.")
@click.option("--lo", required=True, help="A value that passes (with its unit).")
@click.option("--hi", required=True, help="A value that fails.")
@click.option("--tolerance", default=0.005, show_default=True, help="Relative width of the final bracket (> 0).")
@click.option("--seeds", default=1, show_default=True, help="Runs per value (it fails if any seed fails).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
@max_memory_option
@set_option
def margin(
    file: str,
    path: str,
    metric: str,
    until: str,
    lo: str,
    hi: str,
    tolerance: float,
    seeds: int,
    as_json: bool,
    max_memory: str | None,
    overrides: tuple[str, ...],
) -> None:
    """The largest value of PATH before the loop fails the criterion (bisection)."""
    limit = _memory_limit(max_memory)
    load_model(file, overrides)
    from .errors import SimparcError
    from .margin import find_margin, parse_criterion

    try:
        crit = parse_criterion(metric, until)
        with contextlib.redirect_stdout(sys.stderr):  # task code's prints: stdout is the result alone
            result = find_margin(
                file,
                path,
                crit,
                lo,
                hi,
                tolerance,
                seeds,
                overrides,
                progress=None if as_json else lambda v, bad: click.echo(f"  {path} = {v}: {'fails' if bad else 'passes'}", err=True),
                max_bytes=limit,
            )
    except (SimparcError, ValueError) as exc:
        fail(exc)
    if as_json:
        click.echo(
            json.dumps(
                {
                    "path": path,
                    "criterion": str(crit),
                    "passing": result.passing,
                    "failing": result.failing,
                    "values": len(result.runs),
                    "runs": result.simulations,
                }
            )
        )
    else:
        from .units import human_ns

        def shown(v: Any) -> str:  # an exact duration, with a reading beside it: 66445312 ns (66.45 ms)
            if isinstance(v, str) and v.endswith(" ns") and v[:-3].lstrip("-").isdigit() and abs(int(v[:-3])) >= 1000:
                return f"{v} ({human_ns(int(v[:-3]))})"
            return str(v)

        click.echo(
            f"{path}: passes at {shown(result.passing)}, fails at {shown(result.failing)} ({crit}); "
            f"{len(result.runs)} values, {result.simulations} runs"
        )


main.add_command(cosim_group)

if __name__ == "__main__":  # pragma: no cover
    main()
