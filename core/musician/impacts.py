"""Impact detection over a backend's contacts: when did something strike a body, and how hard.

An instrument's :meth:`~musician.interfaces.Instrument.listen` is called after every physics
step. :class:`ImpactDetector` turns the stream of contacts into impacts with a small state
machine:

- *idle*: an impact starts when one of the watched bodies is touched (normal force above
  ``min_force_n``) at least ``refractory_s`` after the previous impact's onset;
- *in contact*: the peak of a strength signal the instrument supplies (e.g. the struck body's
  velocity in m/s; the contact force in N if it supplies none) and of the contact force are kept;
- the impact ends, and is returned once, when the contact lets go or ``refractory_s`` after its
  onset, whichever comes first (so bounces within the refractory time are one impact).

:meth:`ImpactDetector.finish` returns an impact still in progress at the end of a take.
It reads only :meth:`~musician.interfaces.PhysicsBackend.contacts` and ``time_s``, so it works in
every engine; what the body names are in each engine is in ``docs/engines.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Collection

if TYPE_CHECKING:  # pragma: no cover
    from musician.interfaces import PhysicsBackend


@dataclass(frozen=True)
class Impact:
    """One detected impact."""

    onset_s: float
    """Simulation time of the first touching step, in seconds."""
    peak_strength: float
    """Largest strength value seen during the impact (the unit of what the caller supplied;
    newtons when it supplied none)."""
    peak_force_n: float
    """Largest normal contact force on the watched bodies during the impact, in newtons."""
    end_s: float
    """Simulation time at which the impact was closed, in seconds."""


class ImpactDetector:
    """Impacts on a set of bodies (by the backend's body names).

    Parameters
    ----------
    bodies:
        Body (MuJoCo) or link/base (PyBullet) names whose contacts count.
    refractory_s:
        Contacts closer than this to the last onset belong to the same impact (bounces), s.
    min_force_n:
        A contact counts as touching only above this normal force, in newtons.
    """

    def __init__(self, bodies: Collection[str], refractory_s: float = 0.03,
                 min_force_n: float = 0.0) -> None:
        self.bodies = frozenset(bodies)
        self.refractory_s = float(refractory_s)
        self.min_force_n = float(min_force_n)
        self.reset()

    def reset(self) -> None:
        """Forget any impact in progress (call from the instrument's ``reset``)."""
        self._onset_s: float | None = None
        self._peak_strength = 0.0
        self._peak_force_n = 0.0
        self._last_onset_s = float("-inf")

    @property
    def in_contact(self) -> bool:
        """True while an impact is in progress."""
        return self._onset_s is not None

    def contact_force_n(self, backend: "PhysicsBackend") -> float:
        """Largest normal force (N) now of the contacts that touch a watched body (0 if none)."""
        return max((c.normal_force_n for c in backend.contacts()
                    if c.body_a in self.bodies or c.body_b in self.bodies), default=0.0)

    def update(self, backend: "PhysicsBackend", strength: float | None = None) -> Impact | None:
        """Advance the state machine by one step; the impact that just ended, if one did.

        ``strength`` is the instrument's measure of how hard it is being struck now (e.g. the
        struck body's speed in m/s); ``None`` uses the contact force in newtons.
        """
        force = self.contact_force_n(backend)
        touching = force > self.min_force_n
        now = float(backend.time_s)
        value = force if strength is None else float(strength)
        if self._onset_s is None:
            if touching and now - self._last_onset_s >= self.refractory_s:
                self._onset_s, self._last_onset_s = now, now
                self._peak_strength, self._peak_force_n = value, force
            return None
        self._peak_strength = max(self._peak_strength, value)
        self._peak_force_n = max(self._peak_force_n, force)
        if touching and now - self._onset_s < self.refractory_s:
            return None
        return self._close(now)

    def finish(self, backend: "PhysicsBackend") -> Impact | None:
        """The impact still in progress at the end of a take, if any (call from ``finish``)."""
        if self._onset_s is None:
            return None
        return self._close(float(backend.time_s))

    def _close(self, now: float) -> Impact:
        impact = Impact(float(self._onset_s), self._peak_strength, self._peak_force_n, now)
        self._onset_s = None
        return impact
