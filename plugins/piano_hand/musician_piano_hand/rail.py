"""The hand on a rail (issue 14, item 4): a keyboard of more keys than the hand has fingers.

The palm and its four fingers ride a carriage on three prismatic joints, each driven by a
position-servoed linear motor (a Cartesian stage): ``rail_y`` along the keyboard, ``rail_x``
toward the hinges and ``rail_z`` up. The fingers keep their spacing of one white key.

**Hand positions.** Finger ``f`` lies over lateral slot ``slot + f`` (slots in white-key pitches,
keyboard.py's :meth:`~musician_piano_hand.keyboard.Layout.slot`; a black key at a half slot).
In the *white row* (``x = 0, z = 0``, the paper's hand) the fingertips strike the white keys'
fronts, in front of the black keys. In the *black row* the hand sits
``key_length_m - black_key_length_m`` further in and ``black_key_rise_m`` higher, so that a
fingertip strikes a black key as far from its front, and rests as high above it, as above a
white key in the white row. As a pianist's hand, the hand stays where it is while the next
notes lie under its fingers and moves when a note does not:

- up by ``rail_clearance_m`` above the key tops it passes (the black keys' when it leaves or
  enters the black row), sideways (and in or out to change rows), then down, as a pianist
  lifts the hand to shift it.

Each axis follows a trapezoidal velocity profile limited by ``rail_speed_m_s`` and
``rail_accel_m_s2``; the servo (``rail_kp_n_per_m``, critically damped) tracks it. Planning
(:func:`plan_travel`) picks each note's finger so as to travel least (dynamic programming over
the melody), releases the previous key and starts the move ahead of the note that needs it, and
delays a note only when the time between two notes cannot hold the move (logged).

Babbling (:func:`babbling_positions`) visits positions that put a finger over every key: the
white row every four white keys, the black row likewise.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from musician_piano_hand.keyboard import KEY_GAP_M, is_black, layout

log = logging.getLogger(__name__)

N_FINGERS = 4
AXES = ("rail_y", "rail_x", "rail_z")
"""The carriage's joints (and their motors), in the order of a reference (y, x, z)."""
SETTLE_S = 0.02
"""Time the servo is given to settle after a move before the finger starts pressing (s)."""
RELEASE_AFTER_STRIKE_S = 0.02
"""A press ends at the earliest this long after its key is expected to sound (s)."""


@dataclass(frozen=True)
class HandPosition:
    """Where the hand is: finger ``f`` over slot ``slot + f``; ``black``: in the black row."""

    slot: float
    black: bool


def has_rail(config: Any) -> bool:
    """Whether the hand rides the rail: unless the keys are four neighbouring white keys, one
    under each finger of the paper's fixed hand."""
    keys = layout(config)
    return sorted(keys.slot(p) for p in keys.pitches) != list(range(N_FINGERS))


def axes_m(position: HandPosition, config: Any) -> tuple[float, float, float]:
    """The carriage's (y, x, z) in metres at ``position``."""
    c = config
    pitch = c.key_width_m + KEY_GAP_M
    if position.black:
        return (position.slot * pitch, -(c.key_length_m - c.black_key_length_m),
                c.black_key_rise_m)
    return (position.slot * pitch, 0.0, 0.0)


def home(config: Any) -> HandPosition:
    """Where a reset puts the hand: the white-row position nearest the keyboard's middle."""
    keys = layout(config)
    slots = [keys.slot(p) for p in keys.pitches]
    middle = (min(slots) + max(slots)) / 2.0
    return HandPosition(float(max(0, math.floor(middle - 1.5))), False)


def axis_ranges_m(config: Any) -> list[tuple[float, float]]:
    """Travel of each axis (y, x, z), metres (a little beyond the positions it must reach)."""
    c = config
    keys = layout(config)
    pitch = c.key_width_m + KEY_GAP_M
    slots = [keys.slot(p) for p in keys.pitches]
    lo, hi = (min(slots) - N_FINGERS) * pitch, (max(slots) + 1) * pitch
    reach = c.key_length_m - c.black_key_length_m
    return [(lo, hi), (-reach - 0.01, 0.01), (-0.01, c.black_key_rise_m + c.rail_clearance_m + 0.01)]


# -- one axis: a trapezoidal velocity profile ------------------------------------------------

def trapezoid_s(distance_m: float, speed: float, accel: float) -> float:
    """Duration (s) of a rest-to-rest move of ``distance_m`` at most ``speed`` (m/s) and
    ``accel`` (m/s^2)."""
    d = abs(distance_m)
    if d <= speed * speed / accel:
        return 2.0 * math.sqrt(d / accel)
    return d / speed + speed / accel


def trapezoid_at(t_s: float, distance_m: float, speed: float, accel: float) -> float:
    """Displacement (m, signed as ``distance_m``) ``t_s`` into that move."""
    d = abs(distance_m)
    if d == 0.0 or t_s <= 0.0:
        return 0.0
    total = trapezoid_s(d, speed, accel)
    if t_s >= total:
        return distance_m
    peak = min(speed, math.sqrt(d * accel))
    t_acc = peak / accel
    if t_s < t_acc:
        x = 0.5 * accel * t_s * t_s
    elif t_s < total - t_acc:
        x = 0.5 * accel * t_acc * t_acc + peak * (t_s - t_acc)
    else:
        r = total - t_s
        x = d - 0.5 * accel * r * r
    return math.copysign(x, distance_m)


# -- a move between two positions --------------------------------------------------------------

@dataclass(frozen=True)
class Move:
    """A command: carry the hand from ``start`` to ``end`` (the fingers idle). It lasts one
    babbling action (``action_s``) or its travel, whichever is longer."""

    start: HandPosition
    end: HandPosition


def _phases(a: HandPosition, b: HandPosition, config: Any) -> list[tuple[float, tuple, tuple]]:
    """The move's phases: (duration s, from (y, x, z), to (y, x, z)): up by
    ``rail_clearance_m`` above the higher row's key tops, across (and in or out), down."""
    c = config
    pa, pb = axes_m(a, c), axes_m(b, c)
    speed, accel = c.rail_speed_m_s, c.rail_accel_m_s2
    if a == b:
        return []
    top = (c.black_key_rise_m if (a.black or b.black) else 0.0) + c.rail_clearance_m
    up = (pa[0], pa[1], top)
    over = (pb[0], pb[1], top)
    travel = max(trapezoid_s(pb[0] - pa[0], speed, accel), trapezoid_s(pb[1] - pa[1], speed, accel))
    return [(trapezoid_s(top - pa[2], speed, accel), pa, up), (travel, up, over),
            (trapezoid_s(pb[2] - top, speed, accel), over, pb)]


def release_s(config: Any) -> float:
    """Time a finger needs to come off its key once its press ends (s): three fall time
    constants of the activation and 30 ms for the spring to lift it (and the press's latency)."""
    return 3.0 * config.fall_tau_s + 0.03


def move_s(a: HandPosition, b: HandPosition, config: Any) -> float:
    """How long the hand takes from ``a`` to ``b`` (s; 0 when they are the same)."""
    return sum(p[0] for p in _phases(a, b, config))


def move_reference(a: HandPosition, b: HandPosition, t_s: float, config: Any) -> tuple[float, float, float]:
    """The carriage's reference (y, x, z) in metres ``t_s`` into the move from ``a`` to ``b``:
    every axis within the speed and acceleration limits."""
    c = config
    phases = _phases(a, b, c)
    if not phases:
        return axes_m(a, c)
    for duration, p0, p1 in phases:
        if t_s < duration:
            return tuple(p0[i] + trapezoid_at(t_s, p1[i] - p0[i], c.rail_speed_m_s, c.rail_accel_m_s2)
                         for i in range(3))
        t_s -= duration
    return axes_m(b, c)


# -- babbling ----------------------------------------------------------------------------------

def babbling_positions(config: Any) -> list[tuple[HandPosition, list[tuple[int, int]]]]:
    """Positions that put a finger over every key, each with its (finger, key index) pairs:
    per row, from the lowest key up, a position whose finger 0 is over the first key not yet
    covered."""
    keys = layout(config)
    out = []
    for black in (False, True):
        row = [(keys.slot(k.pitch), i) for i, k in enumerate(keys.keys) if k.black == black]
        covered: set[int] = set()
        for slot, index in row:
            if index in covered:
                continue
            pairs = [(int(round(s - slot)), i) for s, i in row if 0 <= s - slot < N_FINGERS
                     and abs((s - slot) - round(s - slot)) < 1e-9]
            covered.update(i for _, i in pairs)
            out.append((HandPosition(slot, black), pairs))
    return out


# -- planning ----------------------------------------------------------------------------------

@dataclass
class Travel:
    """What the rail adds to a plan: each press's finger and position, press starts delayed
    where a move needs more time than the melody gives, and the latest each press may hold
    its key (released before the hand moves on)."""

    fingers: list[int]
    positions: list[HandPosition]
    starts: list[float]
    hold_limits: list[float]
    moves: list[tuple[float, HandPosition, HandPosition]]
    """(start s, from, to) of every move, the first from :func:`home`."""
    start_position: HandPosition

    def track(self, times_s: np.ndarray, shift_s: float, config: Any) -> np.ndarray:
        """The carriage's reference (frames x 3: y, x, z metres) at ``times_s``, the plan
        shifted by ``shift_s``."""
        out = np.empty((len(times_s), 3))
        out[:] = axes_m(self.start_position, config)
        for start, a, b in self.moves:
            t0 = start + shift_s
            t1 = t0 + move_s(a, b, config)
            during = np.nonzero((times_s >= t0) & (times_s < t1))[0]
            for i in during:
                out[i] = move_reference(a, b, float(times_s[i] - t0), config)
            out[times_s >= t1] = axes_m(b, config)
        return out


def plan_travel(config: Any, presses: Sequence[tuple[float, int, int, float]],
                key_pitches: Sequence[int], fingers: Sequence[int] | None = None) -> Travel:
    """Fingers, positions and timing of ``presses`` = [(start s, key index, profile, onset s)]
    on the keys ``key_pitches`` (the learner's classes): see the module docstring. ``fingers``:
    the finger of each press given (e.g. chosen by an earlier call), only the timing planned."""
    c = config
    start_pos = home(c)
    n = len(presses)
    cands = _candidates(c, presses, key_pitches)
    if fingers is None:
        fingers = choose_fingers(c, presses, key_pitches)
    positions = [cands[i][int(fingers[i])] for i in range(n)]
    lift = release_s(c)
    starts = [float(p[0]) for p in presses]
    limits = [math.inf] * n
    moves = []
    previous, prev_index = start_pos, None
    delayed = 0
    for i in range(n):
        d = move_s(previous, positions[i], c)
        if d > 0:
            earliest = 0.0
            if prev_index is not None:
                strike = presses[prev_index][3] - presses[prev_index][0]
                earliest = starts[prev_index] + strike + RELEASE_AFTER_STRIKE_S + lift
            begin = starts[i] - SETTLE_S - d
            if begin < earliest:
                delayed += 1
                starts[i] += earliest - begin
                begin = earliest
            if prev_index is not None:
                limits[prev_index] = begin - lift - starts[prev_index]
            moves.append((begin, previous, positions[i]))
        previous, prev_index = positions[i], i
    if delayed:
        log.warning("the hand's travel delays %d of %d notes (the melody leaves too little time "
                    "to move)", delayed, n)
    return Travel([int(f) for f in fingers], positions, starts, limits, moves, start_pos)


def _candidates(c: Any, presses: Sequence[tuple[float, int, int, float]],
                key_pitches: Sequence[int]) -> list[list[HandPosition]]:
    """Candidate positions of each press: each finger over its key."""
    keys = layout(c)
    slots = [keys.slot(p) for p in key_pitches]
    black = [is_black(p) for p in key_pitches]
    return [[HandPosition(slots[k] - f, black[k]) for f in range(N_FINGERS)]
            for _, k, _, _ in presses]


def choose_fingers(config: Any, presses: Sequence[tuple[float, int, int, float]],
                   key_pitches: Sequence[int]) -> list[int]:
    """The finger (0-3) of each of ``presses`` (as :func:`plan_travel`'s), by dynamic
    programming: least travel, a heavy cost on moves the melody leaves no time for."""
    c = config
    start_pos = home(c)
    n = len(presses)
    cands = _candidates(c, presses, key_pitches)
    release = release_s(c)
    cost = np.array([move_s(start_pos, p, c) for p in cands[0]]) if n else np.zeros(0)
    back = []
    for i in range(1, n):
        gap = presses[i][0] - presses[i - 1][0]
        new_cost, choice = np.empty(N_FINGERS), np.empty(N_FINGERS, int)
        for f, b in enumerate(cands[i]):
            options = []
            for g, a in enumerate(cands[i - 1]):
                d = move_s(a, b, c)
                need = (d + SETTLE_S + release + RELEASE_AFTER_STRIKE_S
                        + (presses[i - 1][3] - presses[i - 1][0])) if d > 0 else 0
                late = max(0.0, need - gap)
                options.append(cost[g] + d + 10.0 * late + (0.001 * abs(f - 1.5)))
            choice[f] = int(np.argmin(options))
            new_cost[f] = options[choice[f]]
        cost = new_cost
        back.append(choice)
    fingers = [0] * n
    if n:
        fingers[-1] = int(np.argmin(cost))
        for i in range(n - 1, 0, -1):
            fingers[i - 1] = int(back[i - 1][fingers[i]])
    return fingers


# -- the model -------------------------------------------------------------------------------

def carriage_mjcf(hand_bodies: str, config: Any) -> tuple[str, str]:
    """(worldbody, actuator) MJCF of the carriage holding ``hand_bodies`` (palm and fingers) on
    its three slide joints, each with its position servo. The carriage's own mass is
    ``rail_carriage_kg``; a reset puts it at :func:`home`."""
    c = config
    y0, x0, z0 = axes_m(home(c), c)
    ranges = axis_ranges_m(c)
    joints = []
    for name, axis, ref, (lo, hi) in zip(AXES, ("0 1 0", "1 0 0", "0 0 1"), (y0, x0, z0), ranges):
        joints.append(f'<joint name="{name}" type="slide" axis="{axis}" ref="{ref:.5f}" '
                      f'range="{lo:.5f} {hi:.5f}" limited="true" damping="0" armature="0"/>')
    body = (f'<body name="carriage" pos="{x0:.5f} {y0:.5f} {z0:.5f}" gravcomp="1">'
            + "".join(joints)
            + f'<geom name="carriage" type="box" pos="0.04 0 0.07" size="0.02 0.02 0.01" '
              f'mass="{c.rail_carriage_kg}" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>'
            + hand_bodies + '</body>')
    kv = 2.0 * math.sqrt(c.rail_kp_n_per_m * (c.rail_carriage_kg + 0.2))  # critically damped
    motors = "".join(
        f'<position name="{name}" joint="{name}" kp="{c.rail_kp_n_per_m}" kv="{kv:.3f}" '
        f'ctrllimited="true" ctrlrange="{lo:.5f} {hi:.5f}" forcelimited="true" '
        f'forcerange="{-c.rail_force_n} {c.rail_force_n}"/>'
        for name, (lo, hi) in zip(AXES, ranges))
    return body, motors


def babbling_plan(config: Any, rng: np.random.Generator, press_type: Any) -> list[tuple[float, Any]]:
    """The babbling commands on the rail: ``babbling_s / action_s`` actions of ``action_s``,
    in takes of ``babbling_take_s`` (each from rest, the hand at :func:`home`). Take ``i`` moves
    the hand to babbling position ``i`` (cycling through :func:`babbling_positions`; a move
    longer than one action holds the next actions too), then presses its fingers in shuffled
    blocks of every (finger, profile) pair of that position, levels in
    [``level_min``, ``level_max``]. ``press_type`` builds a press (actuator.py's ``Press``)."""
    from musician.errors import ConfigError

    c = config
    order_rng = np.random.default_rng(rng.integers(2**63 - 1))
    level_rng = np.random.default_rng(rng.integers(2**63 - 1))
    n_actions = int(c.babbling_s / c.action_s)
    per_take = max(1, int(round(c.babbling_take_s / c.action_s)))
    positions = babbling_positions(c)
    start = home(c)
    moves = [max(1, math.ceil(move_s(start, p, c) / c.action_s - 1e-9)) for p, _ in positions]
    if per_take <= max(moves):
        raise ConfigError(f"babbling_take_s = {c.babbling_take_s} s leaves no time to press on the "
                          f"rail (a take first moves the hand: {max(moves)} action(s))",
                          hint="use babbling_take_s >= 2")
    out: list[tuple[float, Any]] = []
    blocks: dict[int, list[tuple[int, int, int]]] = {}
    take = 0
    while len(out) < n_actions:
        index = take % len(positions)
        position, pairs = positions[index]
        actions: list[Any] = [Move(start, position)] + [Move(position, position)] * (moves[index] - 1)
        block = blocks.setdefault(index, [])  # a position's block goes on where it stopped
        while len(actions) < per_take:
            if not block:
                all_pairs = [(f, k, p) for f, k in pairs for p in range(4)]
                block.extend(all_pairs[i] for i in order_rng.permutation(len(all_pairs)))
            f, k, p = block.pop(0)
            actions.append(press_type(f, p, float(level_rng.uniform(c.level_min, c.level_max)),
                                      position, k))
        for command in actions[:n_actions - len(out)]:
            out.append((len(out) * c.action_s, command))
        take += 1
    return out
