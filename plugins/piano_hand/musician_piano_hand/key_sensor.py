"""The keyboard's key sensors as the hand reads them: how hard did *I* strike that key?

A digital piano measures each key's speed as it goes down and reports it as a MIDI velocity;
a pianist knows, from the feel of the keys, how hard they played. The hand gets the same
knowledge of its *own* strikes: besides its proximal joint angles, :meth:`HandActuator.sense`
reports each key's hinge angle (rad) and angular speed (rad/s) at every control step of
the World (every 4 ms at the default 2 ms physics step and 5 ms ``control_period_s``).
:func:`sensed_strikes` turns those traces into strikes, as a keyboard's firmware would: a
strike is the key passing ``sound_threshold`` of its travel on the way down (armed again
once it rises above ``release_threshold``), its key-front speed taken at the threshold (the
last sample's speed carried over the remaining angle with the acceleration of the last two
samples), and its velocity through the keyboard's velocity curve (``velocity_ref_m_s``,
``velocity_exponent``: the keyboard's own specification, like a digital piano's touch curve).

This is knowledge of the robot's own strikes on its own keyboard, never of a target: the
target's velocity law stays unknown (its recording is heard, nothing else). The samples are
4 ms apart, so the speed is an estimate (on the babbling of the default config, seed 0, within
a few velocity steps of the keyboard's own, which looks at every 2 ms physics step).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from musician_piano_hand.config import PianoHandConfig


def key_sensor_names(config: PianoHandConfig) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The sensor names of each key's hinge angle and angular speed (``<joint>.angle``,
    ``<joint>.speed``), in key order."""
    joints = key_joints(config)
    return tuple(f"{j}.angle" for j in joints), tuple(f"{j}.speed" for j in joints)


def key_joints(config: PianoHandConfig) -> tuple[str, ...]:
    """The keys' hinge joints, in key order."""
    from musician_piano_hand.instrument import key_joint
    from musician_piano_hand.keyboard import parse_keys

    return tuple(key_joint(p) for p in parse_keys(config.keys))


def velocity_of_speed(speed_m_s: float, config: PianoHandConfig) -> float:
    """The keyboard's velocity curve: key-front speed (m/s) to MIDI velocity 1..127."""
    ratio = max(0.0, speed_m_s) / config.velocity_ref_m_s
    return float(np.clip(127.0 * ratio ** config.velocity_exponent, 1.0, 127.0))


def sensed_strikes(sensors: Mapping[str, np.ndarray], rate_hz: float,
                   config: PianoHandConfig) -> np.ndarray:
    """Strikes found in one take's sensor traces: rows (time s from the take's start, key
    index, MIDI velocity), in time order; (0, 3) when the keys were not sensed."""
    from musician_piano_hand.keyboard import layout

    angle_names, speed_names = key_sensor_names(config)
    lengths = [k.length_m for k in layout(config).keys]
    dt = 1.0 / float(rate_hz)
    rows: list[tuple[float, int, float]] = []
    for index, (a_name, s_name, length) in enumerate(zip(angle_names, speed_names, lengths)):
        if a_name not in sensors or s_name not in sensors:
            continue
        q, qd = np.asarray(sensors[a_name], float), np.asarray(sensors[s_name], float)
        full = config.key_travel_m / length
        strike, release = config.sound_threshold * full, config.release_threshold * full
        armed = True
        for k in range(1, len(q)):
            if armed and q[k] >= strike > q[k - 1]:
                armed = False
                speed = max(qd[k - 1], 0.0)
                accel = (qd[k - 1] - qd[k - 2]) / dt if k >= 2 else 0.0
                if speed > 0:  # carried over the angle still to go before the threshold
                    speed = float(np.sqrt(max(speed ** 2 + 2.0 * max(accel, 0.0)
                                              * (strike - q[k - 1]), 0.0)))
                fraction = (strike - q[k - 1]) / max(q[k] - q[k - 1], 1e-12)
                rows.append(((k - 1 + fraction) * dt, index,
                             velocity_of_speed(speed * length, config)))
            elif not armed and q[k] < release:
                armed = True
    rows.sort()
    return np.asarray(rows, float).reshape(-1, 3)
