"""Bad inputs refused in one line, before any work (session 27's fuzzing; findings 5 and 6 are
tested with the sweep in ``test_sweep.py``).

Nothing here starts Ray or a simulation: each input is refused, with exit 2, before either.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import one_error_line
from rich.console import Console

from musician.claims import parse_claim, read_claims
from musician.cli import main
from musician.config import build_config
from musician.errors import ConfigError, MusicianError, OutputError
from musician.outputs import check_output_file
from musician.sweep import check_address
from musician.verify import claims_table
from musician_piano_hand.config import PianoHandConfig


def invoke(*args: str):
    return CliRunner().invoke(main, list(args))


# ---- 1: a cell name longer than a file system allows; a target given twice -----------------

def test_a_sweep_whose_cell_name_would_be_too_long_is_refused_before_it_starts(tmp_path):
    value = "16." + "0" * 300
    out = tmp_path / "sw"
    result = invoke("sweep", "--plugin", "piano_hand", "--set", f"babbling_s={value}",
                    "--out", str(out), "--quiet")
    one_error_line(result, "ConfigError", "bytes, more than the 255", "shorten")
    assert not out.exists()  # refused before anything was written


def test_a_target_given_twice_is_named(tmp_path):
    wav = Path(__file__).parent / "fixtures" / "cross_instrument" / "piano_e4_g4.flac"
    result = invoke("sweep", "--plugin", "piano_hand", "--target", f"{wav},{wav}",
                    "--out", str(tmp_path / "sw"), "--quiet")
    one_error_line(result, "ConfigError", "is given twice")


# ---- 2: --address that cannot name a cluster, or where nothing answers ----------------------

@pytest.mark.parametrize("address, needle", [("", "--address is empty"),
                                             ("127.0.0.1:99999", "port in 1-65535"),
                                             ("127.0.0.1", "HOST:PORT"),
                                             ("127.0.0.1:abc", "HOST:PORT"),
                                             (" 127.0.0.1:6379", "spaces around it")])
def test_an_address_that_is_no_host_and_port_is_a_config_error(address, needle):
    with pytest.raises(ConfigError, match=needle):
        check_address(address)


def test_an_address_where_nothing_answers_is_said_so_before_ray_starts(tmp_path, monkeypatch):
    from musician import sweep

    monkeypatch.setattr(sweep, "ADDRESS_WAIT_S", 1.0)  # a refused port is tried again for 1 s
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there now
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(MusicianError, match="nothing answers at"):
        check_address(f"127.0.0.1:{port}")
    with pytest.raises(MusicianError, match="nothing answers at"):  # Ray's client address
        check_address(f"ray://127.0.0.1:{port}")
    out = tmp_path / "new" / "sw"
    result = invoke("sweep", "--plugin", "piano_hand", "--address", f"127.0.0.1:{port}",
                    "--out", str(out), "--quiet")
    one_error_line(result, "MusicianError", "nothing answers")
    assert not (tmp_path / "new").exists()  # the folders it would have made are gone
    for left_to_ray in (None, "auto", "local", "anyscale://my-cluster"):
        check_address(left_to_ray)
    with socket.socket() as server:  # a port that listens: accepted
        server.bind(("127.0.0.1", 0))
        server.listen()
        check_address(f"127.0.0.1:{server.getsockname()[1]}")


# ---- 3: a claim's text is shown as written, never read as rich markup ------------------------

def test_a_claims_text_with_brackets_is_printed_as_written():
    entries = [{"id": "markup [1]", "paper_figure": "Fig. [/red] closes nothing [12]",
                "test": "a >= 1", "ours": "0.5 [n=5]", "status": "holds"}]
    console = Console(width=200, record=True)
    console.print(claims_table(entries))
    text = console.export_text()
    for shown in ("markup [1]", "[/red] closes nothing [12]", "[n=5]", "holds"):
        assert shown in text, text


# ---- 4: a threshold that is no number is refused, not taken for a metric ---------------------

@pytest.mark.parametrize("right", ["60ms", "0,5", "0.5%", "１.５", "1_000"])
def test_a_threshold_that_is_no_plain_number_is_refused(right):
    entry = {"id": "a", "metric": "note_accuracy", "test": f"note_accuracy >= {right}"}
    with pytest.raises(ConfigError, match="neither a number nor a metric or learner name"):
        parse_claim(entry, ["play_by_ear", "nearest"], "claims.toml")


def test_comparisons_of_metrics_and_learners_still_parse():
    learners = ["play_by_ear", "nearest"]
    claim = parse_claim({"id": "a", "metric": "m", "test": "play_by_ear > nearest"}, learners, "c")
    assert claim.kind == "comparison" and claim.right == "nearest"
    claim = parse_claim({"id": "b", "metric": "m", "test": "m >= 0.5"}, learners, "c")
    assert claim.kind == "threshold"


# ---- 7: an output file that is a folder, or under a file, is refused before the work --------

def test_an_output_file_that_is_a_folder_or_under_a_file_is_refused(tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "dir.mid").mkdir()
    with pytest.raises(OutputError, match="which is a file, not a folder"):
        check_output_file(tmp_path / "afile" / "x.mid", "-o", (".mid",))
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path / "dir.mid", "-o", (".mid",))
    assert check_output_file(tmp_path / "new.mid", "-o", (".mid",)) == tmp_path / "new.mid"
    with pytest.raises(OutputError, match="cannot write"):  # the file system's own refusal
        check_output_file(tmp_path / ("a" * 300 + ".mid"), "-o", (".mid",))
    wav = Path(__file__).parent / "fixtures" / "cross_instrument" / "piano_e4_g4.flac"
    result = invoke("transcribe", str(wav), "-o", str(tmp_path / "afile" / "x.mid"))
    one_error_line(result, "OutputError", "which is a file")
    assert "E4" not in result.stdout  # refused before the recording was heard


# ---- 8: new-plugin --dir of a name that is not UTF-8 -----------------------------------------

def test_new_plugin_refuses_a_folder_name_that_is_not_utf8(tmp_path):
    result = invoke("new-plugin", "toy2", "--dir", str(tmp_path) + "/\udcff")
    one_error_line(result, "OutputError", "not a UTF-8 name")


# ---- 9: a bad value in an earlier layer is refused even where a later one replaces it --------

def test_a_bad_value_under_a_later_override_is_still_refused():
    with pytest.raises(ConfigError, match="babbling_s"):
        build_config(PianoHandConfig, {"babbling_s": True}, {"babbling_s": "16"})
    config = build_config(PianoHandConfig, {"babbling_s": 20.0}, {"babbling_s": "16"})
    assert config.babbling_s == 16.0


# ---- 10: empty option values are refused, as an empty --out is -------------------------------

@pytest.mark.parametrize("args, needle", [
    (["run", "--plugin", "piano_hand", "--learner", ""], "--learner is empty"),
    (["sweep", "--plugin", "piano_hand", "--learner", ",,"], "names no learner"),
    (["sweep", "--plugin", "piano_hand", "--target", ",,"], "names no file"),
    (["run", "--plugin", "piano_hand", "--keys", "--set", "x=1"], "--keys lists"),
])
def test_an_empty_option_value_is_refused(args, needle, tmp_path):
    result = invoke(*args, "--quiet", *([] if "--keys" in args else ["--out", str(tmp_path / "o")]))
    one_error_line(result, "ConfigError", needle)


# ---- 11: a claims file with a byte-order mark reads as config files do -----------------------

def test_a_claims_file_with_a_byte_order_mark_reads(tmp_path):
    path = tmp_path / "claims.toml"
    path.write_bytes(b"\xef\xbb\xbf[sweep]\nseeds = 1\n[[claims]]\nid = \"a\"\n"
                     b"metric = \"note_accuracy\"\ntest = \"note_accuracy >= 0.5\"\n")
    claims = read_claims(path, ["play_by_ear"])
    assert [c.id for c in claims.claims] == ["a"]


# ---- 12: report of a file says it is a file ----------------------------------------------------

def test_report_of_a_file_says_it_is_a_file(tmp_path):
    (tmp_path / "afile").write_text("x")
    result = invoke("report", str(tmp_path / "afile"))
    one_error_line(result, "ReportError", "is a file, not a run")
