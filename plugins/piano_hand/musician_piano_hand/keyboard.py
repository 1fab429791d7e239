"""Which keys the keyboard has and where they lie (issue 14, item 4: two octaves on a moving hand).

``keys`` (config) names the keys: note names separated by spaces or commas (``"C3 D3 E3 F3"``,
the paper's four white keys and the default), chromatic ranges (``"C3-C5"``: every key from C3
to C5, 25 keys), or both (``"C3-E3 G3"``). Sharps and flats are both understood (``C#3``,
``Db3``); MIDI numbering has C4 = 60.

Geometry, in the keyboard's frame (x from the hinges toward the player, y to the right, z up;
the white keys' tops at z = 0, white key ``w`` centred at ``(w - 1.5) * pitch`` so that the
paper's C3 D3 E3 F3 keep their places):

- white keys: ``key_length_m`` x ``key_width_m`` (150 x 23 mm), on a 23.5 mm pitch (the
  standard octave of 164.5 mm). Next to a black key of the keyboard a white key is cut to the
  room the black key leaves it behind the black key's front (its narrow "tail"), as on a piano;
  in front of that, the full width.
- black keys: ``black_key_width_m`` (11.9 mm) wide, ``black_key_length_m`` (100 mm) from the
  same hinge line, their tops ``black_key_rise_m`` (6.4 mm) above the white keys'. Sources:
  a measured Kawai studio upright (black key 15/32 in = 11.9 mm wide at white-key level,
  3 15/16 in = 100 mm long, top 1/4 in = 6.4 mm above the white keys; white key 7/8 in wide,
  6 in visible; freshhoot.com, "What are the dimensions of piano keys"), the common 13.7 mm
  (0.539 in) back spacing of the twelve keys of an octave (quadibloc.com, "The size of the
  piano keyboard"). Deviation: each black key is centred on the line between its two white
  neighbours (on a real piano they sit up to about 2 mm off that line so that the twelve keys
  are equally spaced at the back).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

from musician.errors import ConfigError, shorten

LETTERS = {"C": 0, "D": 2, "E": 4, "F": 5, "G": 7, "A": 9, "B": 11}
ACCIDENTALS = {"": 0, "#": 1, "s": 1, "b": -1}
BLACK_PITCH_CLASSES = frozenset({1, 3, 6, 8, 10})
NOTE_RE = re.compile(r"^([A-Ga-g])(#|s|b|)(-?\d)$")
MAX_KEYS = 88
"""A piano's keys."""
LOWEST, HIGHEST = 21, 108
"""A piano's range (A0, C8): the sampled voice has samples for these."""
KEY_GAP_M = 0.0005
"""Gap between two neighbouring keys (m)."""
STRIKE_FROM_FRONT_M = 0.015
"""The hand's fingertip strikes a key this far behind its front (actuator.py's geometry; the
rail puts it as far behind a black key's front)."""


def touch_scale(key: "Key", white_length_m: float) -> tuple[float, float]:
    """(spring and damping scale, preload-angle scale) that give key ``key`` the white keys'
    touch at the fingertip: a piano's action is regulated to the same down-weight on every key
    (about 50 g), so a shorter black key, struck nearer its hinge, gets a spring that is
    ``(r_black / r_white)^2`` as stiff and a preload angle ``r_white / r_black`` as large
    (r: the strike point's distance from the hinge). White keys: (1, 1)."""
    if not key.black:
        return 1.0, 1.0
    ratio = (key.length_m - STRIKE_FROM_FRONT_M) / (white_length_m - STRIKE_FROM_FRONT_M)
    return ratio * ratio, 1.0 / ratio


def parse_note(text: str) -> int:
    """MIDI number of a note name (``C3`` = 48, ``F#3`` = 54, ``Bb4`` = 70)."""
    m = NOTE_RE.match(text.strip())
    if not m:
        raise ConfigError(f"keys: {shorten(repr(text))} is not a note name (use names like C3, F#3, Bb4, or "
                          f"a range like C3-C5)")
    letter, accidental, octave = m.groups()
    midi = 12 * (int(octave) + 1) + LETTERS[letter.upper()] + ACCIDENTALS[accidental]
    if not LOWEST <= midi <= HIGHEST:
        raise ConfigError(f"keys: {text} lies outside a piano's range A0-C8")
    return midi


def parse_keys(text: str) -> tuple[int, ...]:
    """The MIDI numbers of ``keys`` (see the module docstring), ascending; ConfigError (one
    line) for an unknown note, an empty list, a reversed range or a key named twice. Parsed
    once per distinct text (hearing asks for every onset)."""
    if not isinstance(text, str):
        text = " ".join(str(t) for t in text)
    return _parse_keys_text(text)


@functools.lru_cache(maxsize=64)
def _parse_keys_text(text: str) -> tuple[int, ...]:
    """:func:`parse_keys` of a string (an immutable tuple, so it can be cached)."""
    items = [t for t in re.split(r"[\s,]+", text.strip()) if t]
    if not items:
        raise ConfigError("keys is empty: name at least one key (e.g. 'C3 D3 E3 F3' or 'C3-C5')")
    pitches: list[int] = []
    for item in items:
        if "-" in item.lstrip("-")[1:] and not NOTE_RE.match(item):
            # split after the low note's octave digit: "C-1-G9" is C-1 to G9
            bounds = re.fullmatch(r"(.+?\d)-(.+)", item)
            low_text, high_text = bounds.groups() if bounds else item.partition("-")[::2]
            low, high = parse_note(low_text), parse_note(high_text)
            if high < low:
                raise ConfigError(f"keys: the range {item} is reversed (write it low to high, "
                                  f"e.g. {high_text}-{low_text})")
            pitches.extend(range(low, high + 1))
        else:
            pitches.append(parse_note(item))
    if len(set(pitches)) != len(pitches):
        raise ConfigError(f"keys: {shorten(repr(text))} names a key twice")
    if len(pitches) > MAX_KEYS:
        raise ConfigError(f"keys: {len(pitches)} keys, more than a piano's {MAX_KEYS}")
    return tuple(sorted(pitches))


def is_black(pitch: int) -> bool:
    """Whether the key of MIDI ``pitch`` is a black key."""
    return pitch % 12 in BLACK_PITCH_CLASSES


def white_index(pitch: int) -> float:
    """Position of a key in white-key pitches from C-1: white keys whole, a black key halfway
    between its two white neighbours (C4 = 35, C#4 = 35.5, D4 = 36)."""
    octave, pc = divmod(pitch, 12)
    whites = {0: 0, 2: 1, 4: 2, 5: 3, 7: 4, 9: 5, 11: 6}
    if pc in whites:
        return 7 * octave + whites[pc]
    return 7 * octave + whites[pc - 1] + 0.5


@dataclass(frozen=True)
class Key:
    """One key as built: MIDI ``pitch``, ``black``, lateral centre ``y_m`` of its front,
    ``length_m`` from the hinge to the front, ``width_m``, top ``rise_m`` above the white keys,
    and for a white key the lateral extent ``tail_m`` (lo, hi) of its part behind the black
    keys' fronts."""

    pitch: int
    black: bool
    y_m: float
    length_m: float
    width_m: float
    rise_m: float
    tail_m: tuple[float, float]


@dataclass(frozen=True)
class Layout:
    """Every key of the keyboard, ascending, and the white-key pitch (m)."""

    keys: tuple[Key, ...]
    pitch_m: float
    origin: float
    """White index (:func:`white_index`) of the key at ``y = -1.5 pitch`` (the lowest white key,
    or the white key just below a lowest black key)."""

    @property
    def pitches(self) -> tuple[int, ...]:
        return tuple(k.pitch for k in self.keys)

    def slot(self, pitch: int) -> float:
        """Lateral place of a key in white-key pitches from the first white key (black keys at
        half places)."""
        return white_index(pitch) - self.origin


def key_layout(pitches: tuple[int, ...], white_length_m: float, white_width_m: float,
               black_length_m: float, black_width_m: float, black_rise_m: float) -> Layout:
    """Where each key of ``pitches`` lies and how big it is (metres, see the module docstring)."""
    pitch_m = white_width_m + KEY_GAP_M
    origin = float(int(white_index(min(pitches))))  # a lowest black key: its white neighbour
    present = set(pitches)
    keys = []
    for p in pitches:
        y = (white_index(p) - origin - 1.5) * pitch_m
        if is_black(p):
            keys.append(Key(p, True, y, black_length_m, black_width_m, black_rise_m, (y, y)))
            continue
        lo, hi = y - white_width_m / 2, y + white_width_m / 2
        if p - 1 in present and is_black(p - 1):
            lo = y - pitch_m / 2 + black_width_m / 2 + KEY_GAP_M
        if p + 1 in present and is_black(p + 1):
            hi = y + pitch_m / 2 - black_width_m / 2 - KEY_GAP_M
        keys.append(Key(p, False, y, white_length_m, white_width_m, 0.0, (lo, hi)))
    return Layout(tuple(keys), pitch_m, origin)


def layout(config) -> Layout:
    """The keyboard of a :class:`~musician_piano_hand.config.PianoHandConfig`."""
    c = config
    return key_layout(parse_keys(c.keys), c.key_length_m, c.key_width_m, c.black_key_length_m,
                      c.black_key_width_m, c.black_key_rise_m)
