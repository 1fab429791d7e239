"""The core's hearing of a string plucked again while it still rings, under another note that
sounds louder since (``HearingSettings.string_repluck_dip_db``): the guzheng's own sound model,
the first pluck's tone stopped by the plectrum 50 ms before the new one, as in the robot's takes.
Such re-plucks were the most common note the core missed in issue 13's guzheng takes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from musician.hearing import HearingSettings, transcribe
from musician.registry import PluginRegistry
from musician.runner import resolve_config
from musician.types import NoteEvent


@pytest.fixture(scope="module")
def guzheng():
    info = PluginRegistry().load("guzheng_pr2")
    instrument = info.component("instrument")(resolve_config(info))
    yield instrument
    instrument.close()


@pytest.mark.parametrize("string, other, velocity, gap_s", [
    (71, 74, 75.0, 0.6), (69, 66, 75.0, 0.6), (78, 81, 60.0, 0.6), (74, 76, 60.0, 0.45)])
def test_a_string_plucked_again_under_a_louder_note_is_heard(guzheng, string, other, velocity, gap_s):
    melody = [NoteEvent(0.5, string, 110.0, 0.5), NoteEvent(0.5 + gap_s, other, 110.0, 0.5),
              NoteEvent(0.5 + 2 * gap_s, string, velocity, 0.5)]
    excitations = [guzheng.nominal_excitation(n) for n in melody]
    excitations[0] = replace(excitations[0], release_s=melody[2].onset_s - 0.05)  # stopped
    audio = guzheng.sound(excitations, melody[2].onset_s + 1.5, np.random.default_rng(0))
    heard = transcribe(audio).notes
    assert [n.pitch for n in heard] == [string, other, string]
    assert abs(heard[2].onset_s - melody[2].onset_s) <= 0.05
    without = transcribe(audio, HearingSettings(string_repluck_dip_db=0.0)).notes
    assert [n.pitch for n in without] == [string, other]  # what was heard before the rule
