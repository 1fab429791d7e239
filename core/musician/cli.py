"""The ``musician`` command line: ``plugins``, ``run``, ``check`` and ``transcribe``.

A user error (:class:`~musician.errors.MusicianError`) prints one line with the cause and a
hint and exits with code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import functools
import logging
import sys
from pathlib import Path
from typing import Any, Callable

import click

from musician import __version__
from musician.errors import ConfigError, MusicianError

log = logging.getLogger("musician")


def _handle_errors(func: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        debug = click.get_current_context().find_root().params.get("debug", False)
        try:
            return func(*args, **kwargs)
        except MusicianError as exc:
            if debug:
                raise
            click.echo(f"error: {exc.one_line()}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted: what was written so far is kept", err=True)
            sys.exit(130)
    return wrapper


def _setup_logging(quiet: bool) -> None:
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    root = logging.getLogger()
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    handler.setLevel(logging.WARNING if quiet else logging.INFO)
    for noisy in ("numba", "matplotlib", "PIL", "h5py", "toppra"):
        logging.getLogger(noisy).setLevel(logging.WARNING)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="musician")
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
def main(debug: bool) -> None:
    """Simulated robots that learn to play real instruments by ear."""


@main.command("plugins")
@_handle_errors
def plugins_command() -> None:
    """List installed plugins: name, version, distribution, components, backend, status."""
    from rich.console import Console
    from rich.table import Table

    from musician.registry import PluginRegistry

    registry = PluginRegistry()
    table = Table(show_lines=False)
    for column in ("name", "version", "distribution", "components", "backend", "status"):
        table.add_column(column)
    for info in registry.load_all():
        components = sorted(info.components) + (["config"] if info.config_class else [])
        components += [f"backend:{b}" for b in sorted(info.backends)]
        status = "ok" if info.status == "ok" else f"broken: {info.reason}"
        table.add_row(info.name, info.version, info.distribution, ", ".join(components) or "-",
                      info.backend_name or "-", status)
    Console(width=200).print(table)


@main.command("run")
@click.option("--plugin", "plugin", required=True, help="Plugin to run (see `musician plugins`).")
@click.option("--config", "config_file", type=click.Path(path_type=Path), default=None,
              help="TOML or JSON file of config overrides.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override one config key (repeatable; dotted keys for nested values).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of every random draw.")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), default=None,
              help="Run directory [default: runs/<plugin>/<timestamp>/].")
@click.option("--target", "target", type=click.Path(path_type=Path), default=None,
              help="Audio file (WAV/FLAC) the robot hears; the plugin says what it does with it.")
@click.option("--score", "score", type=click.Path(path_type=Path), default=None,
              help="MIDI file of what the target contains (for the evaluator).")
@click.option("--quiet", is_flag=True, help="No progress bars, warnings only.")
@_handle_errors
def run_command(plugin: str, config_file: Path | None, sets: tuple[str, ...], seed: int,
                out_dir: Path | None, target: Path | None, score: Path | None, quiet: bool) -> None:
    """Run a plugin end to end and write its run directory."""
    from musician import runner
    from musician.config import parse_set_options, read_config_file
    from musician.progress import Progress
    from musician.registry import PluginRegistry

    _setup_logging(quiet)
    if seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer, got {seed}")
    registry = PluginRegistry()
    if plugin not in registry.plugins:
        raise MusicianError(registry.unknown_message(plugin),
                            hint="install it, or choose one of those")
    layers = []
    if config_file is not None:
        layers.append(read_config_file(config_file))
    layers.append(parse_set_options(sets))
    progress = Progress(enabled=False if quiet else None)
    run_dir, result = runner.run(registry, plugin, layers, seed, out_dir, target, score, progress)
    click.echo(f"run directory: {run_dir}")
    for key in sorted(result.metrics):
        click.echo(f"  {key}: {result.metrics[key]}")


@main.command("check")
@click.option("--plugin", "plugin", required=True, help="Plugin to check.")
@_handle_errors
def check_command(plugin: str) -> None:
    """Run the conformance kit on a plugin: one line per check; exit 1 on failure."""
    from musician.conformance import check_plugin

    _setup_logging(quiet=True)
    failed = 0
    for result in check_plugin(plugin):
        line = f"{result.status.upper():7s} {result.name}"
        if result.reason:
            line += f": {result.reason}"
        click.echo(line)
        failed += result.status == "failed"
    if failed:
        click.echo(f"{failed} check(s) failed", err=True)
        sys.exit(1)


@main.command("transcribe")
@click.argument("audio_file", type=click.Path(path_type=Path))
@click.option("-o", "--output", "midi_out", type=click.Path(path_type=Path), default=None,
              help="Write the heard notes to this MIDI file.")
@click.option("--plot", "plot_out", type=click.Path(path_type=Path), default=None,
              help="Write a PNG of the spectrogram with the heard notes.")
@_handle_errors
def transcribe_command(audio_file: Path, midi_out: Path | None, plot_out: Path | None) -> None:
    """Hear a monophonic recording (WAV/FLAC): print its notes, optionally write MIDI."""
    from rich.console import Console
    from rich.table import Table

    from musician.audio_io import read_audio, write_score
    from musician.hearing import plot_transcription, transcribe
    from musician.types import note_name

    _setup_logging(quiet=True)
    audio = read_audio(audio_file)
    score = transcribe(audio)
    table = Table(title=f"{audio_file.name}: {len(score)} notes")
    for column in ("time (s)", "note", "velocity", "loudness (dBFS)", "duration (s)"):
        table.add_column(column, justify="right")
    for n in score:
        table.add_row(f"{n.onset_s:.3f}", note_name(n.pitch) if n.pitch is not None else "?",
                      f"{n.velocity:.0f}", f"{n.loudness_db:.1f}" if n.loudness_db is not None
                      else "-", f"{n.duration_s:.3f}")
    Console(width=100).print(table)
    if midi_out is not None:
        click.echo(f"MIDI written: {write_score(midi_out, score)}")
    if plot_out is not None:
        click.echo(f"plot written: {plot_transcription(audio, score, plot_out)}")


if __name__ == "__main__":  # pragma: no cover
    main()
