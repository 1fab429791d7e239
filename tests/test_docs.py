"""The guide's tables say what the code does: the check tables of README.md and
examples/drum_pad/README.md list exactly the kit's checks, as ``musician check --list`` prints
them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from musician.conformance import list_checks

ROOT = Path(__file__).resolve().parents[1]
ROW = re.compile(r"^\| `(?P<name>[^`]+)` \| (?P<stage>\w+) \| (?P<text>.*) \|$")


def check_table(path: Path) -> list[tuple[str, str, str]]:
    """The rows ``(check, stage, what it guards)`` of the table headed ``| check | stage | ...``."""
    lines = path.read_text(encoding="utf-8").splitlines()
    start = lines.index("| check | stage | what it guards |")
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        match = ROW.match(line)
        assert match, f"{path.name}: a row that is not '| `check` | stage | text |': {line!r}"
        rows.append((match["name"], match["stage"], match["text"]))
    return rows


@pytest.mark.parametrize("readme", ["README.md", "examples/drum_pad/README.md"])
def test_readme_check_table_is_the_kits_list(readme):
    rows = check_table(ROOT / readme)
    kit = list_checks()
    assert [r[0] for r in rows] == [k[0] for k in kit], "the table's checks differ from the kit's"
    for row, check in zip(rows, kit):
        assert row == check, f"{readme}: {row[0]} reads {row[1:]!r}, `musician check --list` {check[1:]!r}"


def test_readme_says_how_big_the_scaffold_is(tmp_path):
    """Section 13's "about N lines in M text files" is what `musician new-plugin` writes."""
    from musician.scaffold import write_plugin

    said = re.search(r"about (\d+) lines in (\d+) text files", (ROOT / "README.md").read_text())
    assert said, "README section 13 no longer says how big the scaffold is"
    root = write_plugin("sized", tmp_path)
    texts = [p for p in root.rglob("*") if p.is_file() and p.suffix != ".mid"]
    lines = sum(len(p.read_text(encoding="utf-8").splitlines()) for p in texts)
    assert int(said[2]) == len(texts)
    assert abs(int(said[1]) - lines) <= 0.05 * lines, f"the scaffold has {lines} lines"


def example_commands(path: Path) -> list[list[str]]:
    """The ``musician ...`` command lines of a Markdown file's ```bash blocks, split like a shell."""
    import shlex

    text = path.read_text(encoding="utf-8")
    blocks = re.findall(r"```bash\n(.*?)```", text, flags=re.S)
    return [shlex.split(line) for block in blocks for line in block.splitlines()
            if line.startswith("musician ")]


def test_the_cross_instrument_example_runs_valid_commands_on_shipped_files():
    """examples/cross_instrument.md: every command parses with the CLI's own options (types,
    choices, --transpose values), and every input it names outside runs/ is in the repository."""
    from musician.cli import main
    from musician.melody_fit import check_modes

    commands = example_commands(ROOT / "examples" / "cross_instrument.md")
    assert [c[1] for c in commands] == ["transcribe", "run", "run", "run", "report"]
    for argv in commands:
        with main.make_context("musician", argv[1:], resilient_parsing=False) as ctx:
            sub = main.get_command(ctx, argv[1])
            sub_ctx = sub.make_context(argv[1], argv[2:])
        params = sub_ctx.params
        if argv[1] == "run":
            check_modes(params["transpose"], params["unplayable"])
            assert params["plugin"] in {"piano_hand", "guzheng_pr2"}
        for value in argv[2:]:
            if "/" in value and not value.startswith("runs/"):
                assert (ROOT / value).is_file(), f"the example names {value}, which is not shipped"
    made = {str(p) for argv in commands for p in argv if p.startswith("runs/")}
    assert "runs/cross/m1_heard.mid" in made  # step 1 writes what step 3's MIDI variant reads
