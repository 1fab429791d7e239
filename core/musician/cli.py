"""The ``musician`` command line: ``plugins``, ``run``, ``sweep``, ``verify``, ``check``,
``report``, ``render``, ``new-plugin`` and ``transcribe``.

A user error (:class:`~musician.errors.MusicianError`) prints one line with the cause and a
hint and exits with code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import functools
import logging
import os
import shlex
import sys
from pathlib import Path
from typing import Any, Callable

import click

from musician import __version__
from musician.errors import ConfigError, MusicianError, Terminated
from musician.failures import OneLineGroup, exit_if_stdout_failed, plugin_bug

log = logging.getLogger("musician")


def _handle_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        debug = _debugging()
        try:
            return func(*args, **kwargs)
        except MusicianError as exc:
            if debug:
                raise
            click.echo(f"error: {exc.one_line()}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM where a sweep turned it into one
            click.echo("interrupted: what was written so far is kept", err=True)
            sys.exit(143 if isinstance(exc, Terminated) or Terminated.received else 130)
        except click.ClickException:  # a usage error: OneLineGroup prints it in one line, exit 2
            raise
        except Exception as exc:  # the last resort: a bug, said in one line (exit 1)
            if debug:
                raise
            exit_if_stdout_failed(exc)
            context = click.get_current_context(silent=True)
            bug = plugin_bug(exc, kwargs.get("plugin"), context.info_name if context else None)
            click.echo(f"error: {bug.one_line()}", err=True)
            sys.exit(bug.exit_code)
    return wrapper


def _debugging() -> bool:
    """Whether ``musician --debug`` was given (tracebacks instead of one-line errors)."""
    return bool(click.get_current_context().find_root().params.get("debug", False))


def _setup_logging(quiet: bool) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.set_name("musician-cli")
    handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    root = logging.getLogger()
    for old in [h for h in root.handlers if h.get_name() == "musician-cli"]:
        root.removeHandler(old)  # a second command in one process (tests) replaces the first's
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    handler.setLevel(logging.WARNING if quiet else logging.INFO)
    for noisy in ("numba", "matplotlib", "PIL", "h5py", "toppra"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


TRANSCRIBE_LONGEST_S = 600.0
"""The longest recording ``musician transcribe`` hears (seconds), refused from its header: the
transcriber holds the whole recording and its spectrograms in memory (1.3 GB for 10 minutes)."""


def _output_file(text: str | None, option: str, suffixes: tuple[str, ...],
                 inputs: tuple[Path | None, ...] = ()) -> Path | None:
    """The output file ``text`` of ``option`` as a Path, checked before any work (``None``
    passes): OutputError for an empty path, for the path of one of ``inputs`` (it would be
    overwritten) or for a suffix not in ``suffixes``."""
    from musician.errors import OutputError
    from musician.outputs import check_output_file

    if text is None:
        return None
    if not text.strip():
        raise OutputError(f"{option} is an empty path", hint=f"name a {' or '.join(suffixes)} file"
                          if suffixes else "name a file to write")
    from musician.errors import shorten

    if text.endswith(("/", os.sep)):  # Path() drops the slash: "out.wav/" would be a file
        raise OutputError(f"{option} {shorten(repr(text), 80)} ends with a slash: a folder, not "
                          "a file", hint=f"name a {' or '.join(suffixes)} file" if suffixes
                          else "name a file to write")
    return check_output_file(Path(text), f"{option} {shorten(repr(text), 80)}", suffixes, inputs)


def _folder(text: str, option: str) -> Path:
    """The folder ``text`` of ``option`` as a Path; OutputError for an empty path (which would
    silently mean the current directory) and for a name that is not UTF-8 (pip, and the command
    printed to install what is written there, cannot name it)."""
    from musician.errors import OutputError, utf8_name

    if not text.strip():
        raise OutputError(f"{option} is an empty path",
                          hint=f"name a folder, or leave {option} out for the current directory")
    if not utf8_name(text):
        raise OutputError(f"{option} {text!r} is not a UTF-8 name", hint="choose a name in UTF-8")
    return Path(text)


def _check_transcribe_length(audio_file: Path) -> float:
    """The duration (s) of ``audio_file`` from its header (see
    :func:`musician.inputs.check_audio_file`); AudioInputError above
    :data:`TRANSCRIBE_LONGEST_S`, before the file is decoded."""
    import math

    from musician.errors import AudioInputError
    from musician.inputs import check_audio_file

    duration = check_audio_file(audio_file, math.inf)
    if duration > TRANSCRIBE_LONGEST_S:
        raise AudioInputError(f"audio file {str(audio_file)!r} lasts {duration:.1f} s; transcribe "
                              f"hears recordings of at most {TRANSCRIBE_LONGEST_S:g} s",
                              hint="cut the recording into shorter parts")
    return duration


@click.group(cls=OneLineGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="musician")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def main(debug: bool) -> None:
    """Simulated robots that learn to play real instruments by ear."""
    from musician import streams

    streams.prepare()


@main.command("plugins")
@_handle_errors
def plugins_command() -> None:
    """List installed plugins: name, version, distribution, components, learners, backend, status."""
    from musician.streams import require_stdout

    require_stdout("the plugins")  # its product is what it prints

    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from musician.registry import PluginRegistry

    registry = PluginRegistry()
    table = Table(show_lines=False)
    for column in ("name", "version", "distribution", "components", "learners", "backend",
                   "status"):
        table.add_column(column)
    for info in registry.load_all():
        components = sorted(info.components) + (["config"] if info.config_class else [])
        components += [f"backend:{b}" for b in sorted(info.backends)]
        status = {"ok": "ok", "needs": info.reason}.get(info.status, f"broken: {info.reason}")
        learners = ", ".join(f"{n} (default)" if n == info.default_learner else n
                             for n in info.learners)
        table.add_row(*(escape(str(text)) for text in (  # "musician[rl]" is not markup
            info.name, info.version, info.distribution, ", ".join(components) or "-",
            learners or "-", info.backend_name or "-", status)))
    Console(width=200).print(table)


@main.command("run")
@click.option("--plugin", "plugin", required=True, help="Plugin to run (see `musician plugins`).")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML or JSON file of config overrides.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override one config key (repeatable; dotted keys for nested values).")
@click.option("--seed", type=int, default=0, show_default=True,
              help="Seed of every random draw, in [0, 2^63).")
@click.option("--out", "out_dir", type=click.Path(), default=None,
              help="Run directory [default: runs/<plugin>/<timestamp>/]. A rerun into it resumes "
                   "only with the same plugin, version, learner, config and seed.")
@click.option("--force", is_flag=True,
              help="Start afresh in --out even if it holds another run (moved aside first).")
@click.option("--keys", "list_keys", is_flag=True,
              help="List the plugin's config keys with type, default (as --learner sets it) and "
                   "allowed range; exit.")
@click.option("--learner", "learner", default=None, metavar="NAME",
              help="One of the plugin's learners (see `musician plugins`) [default: its default].")
@click.option("--target", "target", type=click.Path(path_type=Path), default=None,
              help="Audio file (WAV/FLAC) the robot hears; the plugin says what it does with it.")
@click.option("--score", "score", type=click.Path(path_type=Path), default=None,
              help="MIDI file of what the target contains (for the evaluator).")
@click.option("--transpose", "transpose", default="auto", show_default=True, metavar="auto|none|N",
              help="Shift of the target melody onto the instrument: auto (the shift that makes "
                   "the most notes playable, the smallest on a tie), none, or N semitones.")
@click.option("--unplayable", "unplayable", type=click.Choice(["error", "skip"]), default="error",
              show_default=True, help="Notes still unplayable after transposing: refuse the "
                                      "target before exploring (error), or list and skip them.")
@click.option("--quiet", is_flag=True, help="No progress bars, warnings only.")
@_handle_errors
def run_command(plugin: str, config_file: Path | None, sets: tuple[str, ...], seed: int,
                out_dir: str | None, target: Path | None, score: Path | None, quiet: bool,
                force: bool = False, list_keys: bool = False, learner: str | None = None,
                transpose: str = "auto", unplayable: str = "error") -> None:
    """Run a plugin end to end and write its run directory.

    Every numeric config value is checked against its range before any work (see --keys)."""
    from musician import runner
    from musician.config import parse_set_options, read_config_file
    from musician.domains import check_seed
    from musician.progress import Progress
    from musician.registry import PluginRegistry
    from musician.rundir import check_out_dir

    from musician.melody_fit import check_modes

    _setup_logging(quiet)
    check_seed(seed)
    check_modes(transpose, unplayable)
    if learner is not None and not learner.strip():
        raise ConfigError("--learner is empty",
                          hint="leave it out for the plugin's default, or name one of its learners")
    if list_keys and (sets or config_file is not None):
        raise ConfigError("--keys lists the config's keys and defaults; it takes no --set or "
                          "--config", hint="leave them out (--learner NAME shows a learner's own "
                                           "settings), or run without --keys")
    out_path = check_out_dir(out_dir, create=False)
    registry = PluginRegistry()
    if plugin not in registry.plugins:
        raise registry.unknown_plugin(plugin)
    if list_keys:
        _print_keys(registry, plugin, learner)
        return
    layers = []
    if config_file is not None:
        layers.append(read_config_file(config_file))
    layers.append(parse_set_options(sets))
    progress = Progress(enabled=False if quiet else None)
    run_dir, result = runner.run(registry, plugin, layers, seed, out_path, target, score, progress,
                                 force=force, learner=learner, transpose=transpose,
                                 unplayable=unplayable)
    click.echo(f"run directory: {run_dir}")
    for key in sorted(result.metrics):
        click.echo(f"  {key}: {result.metrics[key]}")


def _sweep_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Options ``sweep`` and ``verify`` share."""
    func = click.option("--address", default=None, metavar="ADDR",
                        help="An existing Ray cluster (auto, host:port) [default: an embedded "
                             "local Ray].")(func)
    func = click.option("--workers", type=int, default=2, show_default=True,
                        help="CPU cores of the embedded Ray (cells run side by side, each on "
                             "the cores its run keeps busy; at most 4 per core of this machine, "
                             "and at least 64 are allowed).")(func)
    func = click.option("--quiet", is_flag=True, help="No progress bar, warnings only.")(func)
    return func


@main.command("sweep")
@click.option("--plugin", "plugin", required=True, help="Plugin to sweep.")
@click.option("--learner", "learners", default="", metavar="A,B",
              help="Learners, comma-separated [default: the plugin's default].")
@click.option("--seeds", default="0", show_default=True, metavar="0-4",
              help="Seeds: ranges and numbers (0-4, 0,2,5), each in [0, 2^63), at most 10 000.")
@click.option("--set", "sets", multiple=True, metavar="KEY=V1,V2",
              help="Config values to sweep (repeatable; the grid is their Cartesian product).")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML or JSON file of overrides every cell gets.")
@click.option("--target", "targets", default="", metavar="F1.wav,F2.wav",
              help="Target audio files, comma-separated [default: the plugin's default target].")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Sweep directory [default: runs/<plugin>/sweep/].")
@_sweep_options
@_handle_errors
def sweep_command(plugin: str, learners: str, seeds: str, sets: tuple[str, ...],
                  config_file: Path | None, targets: str, out_dir: Path | None, address: str | None,
                  workers: int, quiet: bool) -> None:
    """Run a grid of runs (learners x --set values x targets x seeds) on Ray; write
    results.csv, summary.csv, comparisons.csv and plots/ in the sweep directory. Exits 1 when a
    cell failed (the others are kept and written)."""
    from musician.config import read_config_file
    from musician.sweep import SweepSpec, parse_grid_sets, parse_seeds, split_values

    _setup_logging(quiet)
    for text, option, what in ((learners, "--learner", "learner"), (targets, "--target", "file")):
        if text.strip() and not split_values(text):
            raise ConfigError(f"{option} {text!r} names no {what}",
                              hint=f"leave {option} out for the default, or name one")
        if text.strip() and "" in split_values(text, keep_empty=True):
            raise ConfigError(f"{option} {text!r} has an empty item",
                              hint=f"{option} {','.join(split_values(text))}")
    spec = SweepSpec(plugin, split_values(learners), parse_seeds(seeds), parse_grid_sets(sets),
                     split_values(targets) or [""],
                     read_config_file(config_file) if config_file is not None else {})
    outcome = _run_sweep(spec, out_dir or Path("runs") / plugin / "sweep", workers, address, quiet)
    click.echo(f"sweep directory: {outcome.out_dir}")
    failed = outcome.count("failed")
    if failed:  # the finished cells are kept; the same command reruns only the others
        click.echo(f"error: {failed} of {len(outcome.cells)} cells failed (their errors are in "
                   f"{outcome.out_dir / 'results.csv'}); the same command again reruns them",
                   err=True)
        sys.exit(1)


def _run_sweep(spec: Any, out_dir: Path, workers: int, address: str | None, quiet: bool) -> Any:
    """Run a sweep with its progress display; print the cell counts."""
    from musician.sweep import cell_finished, run_sweep
    from musician.sweep_progress import sweep_progress

    cells = spec.cells()
    already = sum(cell_finished(out_dir / "cells" / c.cell_id) for c in cells)
    with sweep_progress(len(cells), already, enabled=False if quiet else None) as report:
        outcome = run_sweep(spec, out_dir, workers, address, report=report)
    click.echo(f"cells: {len(outcome.cells)} ({outcome.count('skipped')} finished earlier, "
               f"{outcome.count('finished')} run now, {outcome.count('failed')} failed)")
    return outcome


@main.command("verify")
@click.option("--plugin", "plugin", required=True, help="Plugin whose paper's claims to check.")
@click.option("--seeds", default=None, metavar="N|0-4",
              help="A count N (seeds 0..N-1), or seeds as sweep takes them (0-4, 0,2,5) "
                   "[default: the claims file's count, usually 5].")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Verify directory [default: runs/<plugin>/verify/].")
@click.option("--claims", "claims_path", type=click.Path(path_type=Path), default=None,
              help="A claims.toml other than the plugin's own.")
@click.option("--strict", is_flag=True, help="Exit 1 unless every claim holds.")
@click.option("--markdown", is_flag=True, help="Also print the table as Markdown.")
@_sweep_options
@_handle_errors
def verify_command(plugin: str, seeds: str | None, out_dir: Path | None, claims_path: Path | None,
                   strict: bool, markdown: bool, address: str | None, workers: int,
                   quiet: bool) -> None:
    """Run the sweep the plugin's claims.toml needs; one row per claim: holds, fails or
    inconclusive (writes claims.json)."""
    from rich.console import Console

    from musician.verify import claims_markdown, claims_table, verify

    _setup_logging(quiet)
    out = out_dir or Path("runs") / plugin / "verify"
    result = verify(plugin, out, lambda spec, d: _run_sweep(spec, d, workers, address, quiet),
                    seeds, claims_path)
    Console(width=200).print(claims_table(result.entries))
    if markdown:
        click.echo(claims_markdown(result.entries))
    counts = {s: sum(e["status"] == s for e in result.entries)
              for s in ("holds", "fails", "inconclusive")}
    click.echo(f"claims: {counts['holds']} hold, {counts['fails']} fail, "
               f"{counts['inconclusive']} inconclusive; {out / 'claims.json'}")
    if strict and not result.all_hold:
        sys.exit(1)


def _print_keys(registry: Any, plugin: str, learner: str | None = None) -> None:
    """``key  type  default  range`` of every config key of ``plugin``, the defaults as learner
    ``learner`` (``None``: the default learner) sets them."""
    from musician.config import key_table
    from musician.runner import resolve_config

    info = registry.get(plugin)
    defaults = resolve_config(info, learner=learner)  # PluginError for a plugin with no config
    for key, type_name, default, domain in key_table(info.config_class, defaults):
        click.echo(f"{key}\t{type_name}\t{default}\t{domain}".rstrip())


@main.command("report")
@click.argument("dirs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", "out", type=click.Path(), default=None,
              help="Page to write, an .html file [default: DIR/report.html; compare.html for several runs].")
@click.option("--embed", is_flag=True, help="Inline images and audio: one file to mail.")
@_handle_errors
def report_command(dirs: tuple[Path, ...], out: str | None, embed: bool) -> None:
    """Write report.html of a run, sweep or verify directory, or compare several runs (each
    directory once)."""
    from musician.report import write_report

    out_path = _output_file(out, "-o", (".html", ".htm"))  # never a run's own file, a user's MIDI
    _check_report_dirs(dirs)
    _check_not_another_runs_page(out_path, dirs)
    _setup_logging(quiet=True)
    click.echo(f"report: {write_report(list(dirs), out_path, embed=embed)}")


def _check_report_dirs(dirs: tuple[Path, ...]) -> None:
    """RunDirectoryError for a ``musician report`` directory whose name the page cannot show
    (not UTF-8) or the file system cannot look up (a name too long)."""
    from musician.errors import utf8_name
    from musician.rundir import RunDirectoryError

    for folder in dirs:
        if not utf8_name(str(folder)):
            raise RunDirectoryError(f"{str(folder)!r} is not a UTF-8 name (the page names it)",
                                    hint="rename the directory in UTF-8")
        try:
            folder.is_dir()
        except OSError as exc:
            raise RunDirectoryError(f"cannot look up {str(folder)[:80]!r}: {exc.strerror or exc}",
                                    hint="give a shorter path") from None


def _check_not_another_runs_page(out: Path | None, dirs: tuple[Path, ...]) -> None:
    """OutputError if ``out`` is the ``report.html`` of a run, sweep or verify directory other
    than ``dirs`` (it would silently become a page of another run)."""
    from musician.errors import OutputError
    from musician.outputs import same_file
    from musician.report import is_run_dir, is_sweep_dir
    from musician.report.run_report import REPORT_FILE

    if out is None or out.name.lower() != REPORT_FILE:  # (a case-insensitive disk: the same file)
        return
    home = out.parent
    if not (is_run_dir(home) or is_sweep_dir(home)) or any(same_file(home, d) for d in dirs):
        return
    raise OutputError(f"-o {str(out)!r} is the page of another run directory, {str(home)!r}; "
                      "writing it would replace that run's own report",
                      hint="choose another output path, or leave -o out to write DIR/report.html")


@main.command("check")
@click.option("--plugin", "plugin", default=None, help="Plugin to check.")
@click.option("--list", "list_only", is_flag=True,
              help="Print every check with what it guards, and exit.")
@_handle_errors
def check_command(plugin: str | None, list_only: bool) -> None:
    """Run the conformance kit on a plugin: one line per check (with the cause and a hint when
    it fails); exit 1 if any failed. --list (alone) prints the checks, the same for every plugin."""
    from musician.streams import require_stdout

    require_stdout("the checks")  # its product is what it prints

    from musician.conformance import check_plugin, list_checks
    from musician.registry import PluginRegistry

    if list_only and plugin is not None:
        raise ConfigError("--list prints the kit's checks, which are the same for every plugin; "
                          "it takes no --plugin", hint="give --list alone, or --plugin NAME to run "
                                                       "the checks on that plugin")
    if list_only:
        for name, stage, guards in list_checks():
            click.echo(f"{name} [{stage}]: {guards}")
        return
    if plugin is None:
        raise ConfigError("give --plugin NAME to check a plugin, or --list to see the checks",
                          hint="see `musician check --help`")
    _setup_logging(quiet=True)
    registry = PluginRegistry()
    if _debugging():  # a plugin that does not load raises, with the traceback of what broke it
        registry.get(plugin)
    failed = not_run = 0
    for result in check_plugin(plugin, registry):
        line = f"{result.status.upper():7s} {result.name}"
        if result.reason:
            line += f": {result.reason}"
        click.echo(line)
        failed += result.status == "failed"
        not_run += result.status == "not run"
    if failed or not_run:
        click.echo(f"{failed} check(s) failed, {not_run} not run", err=True)
        sys.exit(1)


@main.command("render")
@click.option("--plugin", "plugin", required=True, help="Plugin whose audio model renders.")
@click.option("--score", "score", required=True, type=click.Path(path_type=Path),
              help="MIDI file to render.")
@click.option("-o", "--out", "out", required=True, type=click.Path(),
              help="Audio file to write (.wav or .flac; not the score).")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML or JSON file of config overrides.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override one config key.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the audio model.")
@click.option("--tail", "tail_s", type=float, default=1.0, show_default=True,
              help="Seconds of audio after the score ends.")
@_handle_errors
def render_command(plugin: str, score: Path, out: str, config_file: Path | None,
                   sets: tuple[str, ...], seed: int, tail_s: float) -> None:
    """Render a score through a plugin's audio model (no physics) to a WAV or FLAC file. The
    score with its tail may last as long as the plugin's longest target."""
    from musician.config import parse_set_options, read_config_file
    from musician.domains import check_seed
    from musician.registry import PluginRegistry
    from musician.render import RENDER_SUFFIXES, render_score

    _setup_logging(quiet=True)  # warnings as "WARNING: ...", as the other commands say them
    out_path = _output_file(out, "-o", RENDER_SUFFIXES, (score, config_file))
    check_seed(seed)
    if not 0 <= tail_s <= 60:  # also refuses NaN
        raise ConfigError(f"--tail must be between 0 and 60 s, got {tail_s}")
    registry = PluginRegistry()
    if plugin not in registry.plugins:
        raise registry.unknown_plugin(plugin)
    layers = [read_config_file(config_file)] if config_file is not None else []
    layers.append(parse_set_options(sets))
    audio = render_score(registry, plugin, score, out_path, layers, seed, tail_s)
    click.echo(f"wrote {out_path} ({audio.duration_s:.2f} s at {audio.sample_rate} Hz)")


@main.command("new-plugin")
@click.argument("name")
@click.option("--backend", type=click.Choice(["mujoco", "pybullet"]), default="mujoco",
              show_default=True, help="Physics engine of the new plugin.")
@click.option("--dir", "directory", type=click.Path(), default=".",
              show_default=True, help="Folder in which the package folder NAME is written.")
@_handle_errors
def new_plugin_command(name: str, backend: str, directory: str) -> None:
    """Write a new plugin package NAME that passes `musician check` untouched (NAME: a
    lower-case identifier of at most 64 characters, not the name of an installed plugin)."""
    from musician.scaffold import write_plugin

    root = write_plugin(name, _folder(directory, "--dir"), backend)
    click.echo(f"wrote {root}")
    click.echo(f"next: pip install -e {shlex.quote(str(root))} && musician check --plugin "
               f"{shlex.quote(name)}")


@main.command("transcribe")
@click.argument("audio_file", type=click.Path(path_type=Path))
@click.option("-o", "--output", "midi_out", type=click.Path(), default=None,
              help="Write the heard notes to this MIDI file (.mid or .midi).")
@click.option("--plot", "plot_out", type=click.Path(), default=None,
              help="Write a PNG (.png) of the spectrogram with the heard notes.")
@_handle_errors
def transcribe_command(audio_file: Path, midi_out: str | None, plot_out: str | None) -> None:
    """Hear a monophonic recording (WAV/FLAC, at most 600 s): print its notes, optionally
    write MIDI."""
    from musician.streams import require_stdout

    if midi_out is None and plot_out is None:  # then its product is what it prints
        require_stdout("the notes")

    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from musician.audio_io import read_audio, write_score
    from musician.hearing import plot_transcription, transcribe
    from musician.types import note_name

    midi_path = _output_file(midi_out, "-o", (".mid", ".midi"), (audio_file,))
    plot_path = _output_file(plot_out, "--plot", (".png",), (audio_file,))
    _setup_logging(quiet=True)
    _check_transcribe_length(audio_file)
    audio = read_audio(audio_file)
    score = transcribe(audio)
    table = Table(title=f"{escape(audio_file.name)}: {len(score)} notes")  # a file's "[x]" is no markup
    for column in ("time (s)", "note", "velocity", "loudness (dBFS)", "duration (s)"):
        table.add_column(column, justify="right")
    for n in score:
        table.add_row(f"{n.onset_s:.3f}", note_name(n.pitch) if n.pitch is not None else "?",
                      f"{n.velocity:.0f}", f"{n.loudness_db:.1f}" if n.loudness_db is not None
                      else "-", f"{n.duration_s:.3f}")
    Console(width=100).print(table)
    if midi_path is not None:
        click.echo(f"MIDI written: {write_score(midi_path, score)}")
    if plot_path is not None:
        click.echo(f"plot written: {plot_transcription(audio, score, plot_path)}")


if __name__ == "__main__":  # pragma: no cover
    main()
