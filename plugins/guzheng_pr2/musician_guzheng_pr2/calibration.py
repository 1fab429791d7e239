"""Calibration of the onset projection, learnt from the robot's own plucks (IV-D).

At the detected release the plectrum tip is not on the string's axis: it is past it in the pluck
direction (by about the deflection offset, plus the unsensed backlash that pulls the arm behind
its motion) and a little above or below it. The robot cannot measure this offset directly; it
learns it from the self-consistency of its own validated onsets:

    lateral_i = L0_s + L1_s t_i + dir_i (a + b (delta_y_i - DELTA_REF_M)
                                         + e (delta_z_i - DELTA_Z_REF_M) + f (rho_i - RHO_REF_RAD)
                                         + g (rho_i - RHO_REF_RAD)^2 + h (F_i - FORCE_REF_N))
    height_i  = H0_s + H1_s t_i + dir_i c

where ``t``, ``lateral`` and ``height`` are the sensed tip at the release in the frame of the
robot's prior (kinesthetic) model of string ``s`` (along, across, up), ``dir`` is +1 inwards and
-1 outwards, and ``(L0_s, L1_s, H0_s, H1_s)`` place each string's line. The shared ``a, b, c`` are
what makes inward and outward onsets, at any deflection, fall on one line; they are estimated by
ridge-regularised linear least squares towards the nominal primitive (``a = DELTA_REF_M, b = 1,
c = 0``: the tip is at the waypoint, ``delta_y`` past the string). ``e, f, g`` say how the release
point moves with the waypoint's height and angle (a steep or deep waypoint lets the string slip
off earlier or later; prior 0): the geometry stage's fixed waypoint leaves them at the prior, and
they are learnt once AVPE's plucks vary ``delta_z`` and ``rho`` (the learner refits after every
validated AVPE onset and projects each onset with the calibration of the onsets before it).
``h`` says how far the sensed tip is past the string per newton of the sensed peak finger force
``F``: the compliant finger lags the arm by the force over its stiffness, and the string is
deflected by the force over its own, before it slips off (dev seed 12, session 9's run: fitted to
the sensed tips of the 394 valid AVPE onsets with per-string lines and the primitive terms, it
is 1.5 mm/N and lowers their lateral scatter from 3.0 to 2.3 mm; prior 0); the arm's links,
which yield under the pluck's load behind the encoders, add to it unsensed.

``h`` is fitted only once the onsets determine it: when its standard error from the onsets
alone (:func:`force_term_se`: plain least squares with every term, the residual scatter) is at
most ``FORCE_SE_MAX_M_PER_N``; until then ``h = 0`` and the fit is the one without the force
column. Measured on the geometry onsets of dev seeds 10 and 12 (session 11's main runs, 13
strings, 200 valid onsets each, offline): the unguarded fit gives ``h`` 1.3 and 2.4 mm/N after
20 onsets against 1.1 and 0.9 mm/N after 200; the standard error is infinite below about 35
onsets (each string's line takes two), 0.39 and 0.46 mm/N at 40, 0.32 and 0.26 at 50, 0.22 and
0.20 at 60, 0.10 and 0.09 at 200, and at 0.3 mm/N the estimates (1.4 and 1.0 mm/N) lie within
0.3 mm/N of the 200-onset ones. The small configuration of the tests (two strings, 22 own valid
onsets on seed 0) stays at 0.45-0.50 mm/N, so its calibration is the one without ``h`` (there,
unguarded, ``h`` came out at about 2 mm/N and the cross-instrument melody dropped to 0.778).
The AVPE stage's fit (``waypoint_terms``, config ``calibration_waypoint_terms``, since session 15)
adds, to the lateral offset, the second-order terms of the scaled waypoint ``y, z, r``
(:data:`WAYPOINT_SCALES`; ``dir (q1 y^2 + q2 z^2 + q3 y z + q4 y r + q5 z r)``) and, to the
height, ``k1 y + k2 z + k3 r + k4 (F - F_ref)``: the release happens when the blade's edge rises
past the string, so where along the spline path through the waypoints the tip is then moves
non-linearly with the waypoint (dev seed 10, main's run replayed with its per-pluck random
terms removed: the systematic lateral residual of AVPE's onsets about their geometry lines,
1.83 mm rms after per-string offsets and the first-order and force terms, is 1.55 mm with the
second-order ones in-sample; a force term scaled by the string's stiffness at the pluck point
explains nothing more). They vanish at the geometry
stage's waypoint and the geometry stage never fits them, so its calibration and every string
model are unchanged. Only ``a + a`` (the in/out gap) is
observable, so the string is assumed midway between the two (a symmetric release). No constant
is taken from the simulator; :func:`fit_calibration` is the whole procedure, run by the learner
after every geometry pluck.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

DELTA_REF_M = 0.006
"""Deflection offset about which the slope ``b`` is taken (the geometry stage's default)."""
DELTA_Z_REF_M = -0.002
"""Waypoint height about which ``e`` is taken (the geometry stage's default ``delta_z_m``)."""
RHO_REF_RAD = 0.9
"""Waypoint angle about which ``f`` and ``g`` are taken (the geometry stage's default ``rho_rad``)."""
PRIOR_STD = (0.01, 0.5, 0.005)
"""Prior standard deviations of ``a`` (m), ``b`` (1) and ``c`` (m) about the nominal primitive."""
SHAPE_PRIOR_STD = (0.5, 0.005, 0.005)
"""Prior standard deviations of ``e`` (1), ``f`` (m/rad) and ``g`` (m/rad^2) about 0 (assumption:
a few millimetres over the explored ``delta_z`` and ``rho``, as the release geometry allows)."""
ONSET_STD_M = 0.001
"""Expected scatter of one onset about its line (m), which weighs the data against the prior."""
FORCE_REF_N = 1.0
"""Sensed peak finger force about which ``h`` is taken (N). The nominal ``a = 6 mm, b = 1`` hold
at this force. It is below the geometry stage's typical pluck (a median sensed peak of 2.2-3.0 N
on development seeds 10-12, session 10), so with ``h`` learnt the fitted ``a`` and ``b`` absorb
``h (F - 1 N)`` at those plucks (replays: ``b`` 0.45-0.9 instead of about 1); the projections
still improved. Moving the reference to about 2.3 N is a learner change that needs a verify."""
FORCE_PRIOR_STD = 0.003
"""Prior standard deviation of ``h`` about 0 (m/N; assumption: a compliance of the order of the
finger spring's, 1 / (600 N/m) = 1.7 mm/N, plus as much again for the string's deflection before
it slips off, bounds it by about 4 mm/N)."""
FORCE_SE_MAX_M_PER_N = 0.0003
"""Largest standard error of ``h`` (from the onsets alone, :func:`force_term_se`) at which the
calibration fits ``h``; above it ``h`` stays 0 (see the module docstring for the data behind it)."""
FORCE_MIN_DOF = 8
"""Fewest degrees of freedom (onsets minus lateral terms) with which ``h`` is considered at all."""
MIN_ONSETS = 4
"""Fewer validated onsets than this leave the nominal calibration."""
WAYPOINT_SCALES = (0.01, 0.005, 0.3)
"""Scales (m, m, rad) by which ``delta_y - DELTA_REF_M``, ``delta_z - DELTA_Z_REF_M`` and
``rho - RHO_REF_RAD`` are divided in the second-order and height terms (about the spread of
AVPE's waypoints), so that their coefficients are lengths."""
WAYPOINT_MIN_ONSETS = 50
"""Fewest validated onsets with a waypoint angle other than the geometry stage's
(``fit_calibration``'s ``geometry_rho_rad``, the config's ``rho_rad``: mostly AVPE's own; a
geometry retry after an invalid onset also raises the angle) with which the AVPE fit adds
the second-order and height terms (about five per new column); with fewer the fit is the one
without them (the small test configuration has at most 16: fitted from those, extreme waypoints
extrapolated the nine terms and its projection error rose to 9.3 mm)."""
SECOND_ORDER_PRIOR_STD = 0.003
"""Prior standard deviation (m per unit of the scaled waypoint) of the AVPE stage's second-order
lateral terms and its height terms about 0 (assumption: a few millimetres over the explored
waypoints, as the release geometry allows)."""


@dataclass(frozen=True)
class ProjectionCalibration:
    """Where the string is relative to the sensed tip at the release."""

    a_m: float = DELTA_REF_M
    """Lateral offset of the tip past the string in the pluck direction at ``DELTA_REF_M``."""
    b: float = 1.0
    """Growth of that offset per metre of deflection offset."""
    c_m: float = 0.0
    """Height of the tip above the string's axis times the direction (half the in/out gap)."""
    e: float = 0.0
    """Growth of the lateral offset per metre of waypoint height ``delta_z``."""
    f_m: float = 0.0
    """Growth of the lateral offset per radian of waypoint angle ``rho`` (m/rad)."""
    g_m: float = 0.0
    """Curvature of the lateral offset in ``rho`` (m/rad^2)."""
    h_m_per_n: float = 0.0
    """Growth of the lateral offset per newton of sensed peak finger force (m/N)."""
    lateral2_m: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    """Second-order lateral terms (m), times the direction, of the scaled waypoint ``(y, z, r)``
    (:data:`WAYPOINT_SCALES`): ``y^2, z^2, y z, y r, z r`` (``r^2`` is ``g``). Learnt only by the
    AVPE stage's fit (``fit_calibration(..., waypoint_terms=True)``); 0 otherwise."""
    height_m: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    """Height terms (m; the last m/N), not signed by the direction: how the tip's height above
    the string at the release moves with the scaled ``y, z, r`` and the sensed force minus
    ``force_ref_n``. Learnt only by the AVPE stage's fit; 0 otherwise."""
    force_ref_n: float = FORCE_REF_N
    """Sensed peak force (N) about which ``h`` and the height's force term are taken."""
    height_lines: tuple[tuple[int, float, float], ...] = ()
    """Per string ``(string, H0 m, H1)``: the height of its onsets' line above the robot's prior
    model, ``H0 + H1 t`` at ``t`` metres along it, without the direction's and the waypoint's
    terms. Only a fit with release slopes (:func:`fit_calibration`'s ``slopes``) has them; the
    release slide (:meth:`slide`) moves an onset along its path to this line."""

    def slide(self, tip_m: np.ndarray, direction: int, slope: float | None, string: int | None,
              head: np.ndarray | None, u: np.ndarray | None, n: np.ndarray, w: np.ndarray
              ) -> np.ndarray:
        """The sensed tip moved back along its own rising path to the string's height line:
        ``-direction * slope * rise * n``, ``rise`` its height above :attr:`height_lines`
        (m); the tip itself without a slope, a string line or the prior frame."""
        tip = np.asarray(tip_m, float)
        line = next((ln for ln in self.height_lines if ln[0] == string), None)
        if slope is None or line is None or head is None or u is None:
            return tip
        d = tip - np.asarray(head, float)
        rise = float(d @ np.asarray(w, float)) - (line[1] + line[2] * float(d @ np.asarray(u, float)))
        return tip - direction * float(slope) * rise * np.asarray(n, float)

    def offset(self, direction: int, delta_y_m: float, n: np.ndarray, w: np.ndarray,
               delta_z_m: float = DELTA_Z_REF_M, rho_rad: float = RHO_REF_RAD,
               force_n: float = FORCE_REF_N) -> np.ndarray:
        """Vector from the string's projected point to the sensed tip (m)."""
        r = float(rho_rad) - RHO_REF_RAD
        lateral = (self.a_m + self.b * (float(delta_y_m) - DELTA_REF_M)
                   + self.e * (float(delta_z_m) - DELTA_Z_REF_M) + self.f_m * r + self.g_m * r * r
                   + self.h_m_per_n * (float(force_n) - self.force_ref_n))
        height = direction * self.c_m
        if any(self.lateral2_m) or any(self.height_m):
            lateral += float(np.dot(self.lateral2_m, _second_order(delta_y_m, delta_z_m, rho_rad)))
            height += float(np.dot(self.height_m, _height_terms(delta_y_m, delta_z_m, rho_rad,
                                                                  float(force_n) - self.force_ref_n)))
        return direction * lateral * np.asarray(n, float) + height * np.asarray(w, float)

    def project(self, tip_m: np.ndarray, direction: int, delta_y_m: float, n: np.ndarray,
                w: np.ndarray, delta_z_m: float = DELTA_Z_REF_M,
                rho_rad: float = RHO_REF_RAD, force_n: float = FORCE_REF_N,
                slope: float | None = None, string: int | None = None,
                head: np.ndarray | None = None, u: np.ndarray | None = None) -> np.ndarray:
        """The onset's point on the string at rest (with ``slope``, ``string`` and the prior
        frame's ``head`` and ``u``: after the release slide, :meth:`slide`)."""
        tip = self.slide(tip_m, direction, slope, string, head, u, n, w)
        return tip - self.offset(direction, delta_y_m, n, w, delta_z_m, rho_rad, force_n)

    def to_dict(self) -> dict:
        """Plain JSON values."""
        return asdict(self)


def _scaled(delta_y_m: float, delta_z_m: float, rho_rad: float) -> tuple[float, float, float]:
    """The waypoint about the geometry stage's, divided by :data:`WAYPOINT_SCALES` (1)."""
    return ((float(delta_y_m) - DELTA_REF_M) / WAYPOINT_SCALES[0],
            (float(delta_z_m) - DELTA_Z_REF_M) / WAYPOINT_SCALES[1],
            (float(rho_rad) - RHO_REF_RAD) / WAYPOINT_SCALES[2])


def _second_order(delta_y_m: float, delta_z_m: float, rho_rad: float) -> np.ndarray:
    """The columns of :attr:`ProjectionCalibration.lateral2_m` (before the direction's sign)."""
    y, z, r = _scaled(delta_y_m, delta_z_m, rho_rad)
    return np.array([y * y, z * z, y * z, y * r, z * r])


def _height_terms(delta_y_m: float, delta_z_m: float, rho_rad: float, force_dev_n: float
                  ) -> np.ndarray:
    """The columns of :attr:`ProjectionCalibration.height_m` (``force_dev_n``: the sensed force
    minus the reference force, N)."""
    y, z, r = _scaled(delta_y_m, delta_z_m, rho_rad)
    return np.array([y, z, r, float(force_dev_n)])


def fit_calibration(samples: list[tuple],
                    frames: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                    waypoint_terms: bool = False,
                    slopes: list[float] | None = None,
                    geometry_rho_rad: float = RHO_REF_RAD) -> ProjectionCalibration:
    """Least-squares calibration from validated onsets.

    ``samples``: ``(string, direction, delta_y m, sensed tip m[, delta_z m, rho rad[, sensed
    peak force N]])`` per onset (without the waypoint's two: the geometry stage's waypoint;
    without the force: ``FORCE_REF_N``); ``frames``: per string the prior frame ``(head, u
    along, n across, w up)``. ``waypoint_terms``: also fit the second-order lateral terms and
    the height terms (:attr:`ProjectionCalibration.lateral2_m`, ``height_m``; priors 0 +-
    :data:`SECOND_ORDER_PRIOR_STD`), as the AVPE stage does, once at least
    :data:`WAYPOINT_MIN_ONSETS` onsets have a waypoint angle other than ``geometry_rho_rad``
    (the geometry stage's, the config's ``rho_rad``; AVPE varies it); without it (the geometry
    stage), or with fewer such onsets, the fit is the one without them, column for column.

    ``slopes`` (one per sample, the sensed path's advance in the pluck direction per unit rise
    at the release): the release slide. The height is fitted first; each onset's lateral offset
    is then taken after moving its tip back along its path by its height above its string's
    height line (:attr:`ProjectionCalibration.height_lines`), so that onsets released higher up
    their rising path (the one-way vertical backlash, the vertical jitter) do not shift the
    string. Without them the lateral offset is the sensed tip's (the symmetric-release fit)."""
    if slopes is not None:
        slopes = [k for k, s in zip(slopes, samples) if s[0] in frames]
    samples = [tuple(s) + (DELTA_Z_REF_M, RHO_REF_RAD, FORCE_REF_N)[len(s) - 4:]
               for s in samples if s[0] in frames]
    if len(samples) < MIN_ONSETS:
        return ProjectionCalibration()
    strings = sorted({s[0] for s in samples})
    col = {s: k for k, s in enumerate(strings)}
    n_s = len(strings)
    if waypoint_terms and sum(abs(s[5] - geometry_rho_rad) > 1e-9 for s in samples) < WAYPOINT_MIN_ONSETS:
        waypoint_terms = False  # too few of AVPE's varied onsets to determine the new terms
    n2 = 5 if waypoint_terms else 0  # second-order lateral columns, before the force's
    nh = 4 if waypoint_terms else 0  # height columns after the direction's
    rows_lat, y_lat, rows_h, y_h = [], [], [], []
    for s, direction, dy, tip, dz, rho, force in samples:
        head, u, n, w = frames[s]
        d = np.asarray(tip, float) - head
        t = float(d @ u)
        r = np.zeros(2 * n_s + 6 + n2)
        r[2 * col[s]], r[2 * col[s] + 1] = 1.0, t
        dr = rho - RHO_REF_RAD
        shape = [1.0, dy - DELTA_REF_M, dz - DELTA_Z_REF_M, dr, dr * dr]
        if waypoint_terms:
            shape += list(_second_order(dy, dz, rho))
        r[-6 - n2:] = direction * np.array(shape + [float(force) - FORCE_REF_N])
        rows_lat.append(r)
        y_lat.append(float(d @ n))
        rh = np.zeros(2 * n_s + 1 + nh)
        rh[2 * col[s]], rh[2 * col[s] + 1] = 1.0, t
        rh[2 * n_s] = direction
        if waypoint_terms:
            rh[2 * n_s + 1:] = _height_terms(dy, dz, rho, float(force) - FORCE_REF_N)
        rows_h.append(rh)
        y_h.append(float(d @ w))
    height_priors = {2 * n_s: (0.0, PRIOR_STD[2])}
    height_priors.update({2 * n_s + 1 + j: (0.0, SECOND_ORDER_PRIOR_STD) for j in range(nh)})
    xh = _solve(np.array(rows_h), np.array(y_h), height_priors)
    lines: tuple[tuple[int, float, float], ...] = ()
    if slopes is not None:
        lines = tuple((s, float(xh[2 * col[s]]), float(xh[2 * col[s] + 1])) for s in strings)
        for i, (s, direction, *_rest) in enumerate(samples):
            rise = y_h[i] - (xh[2 * col[s]] + xh[2 * col[s] + 1] * rows_h[i][2 * col[s] + 1])
            y_lat[i] -= direction * float(slopes[i]) * rise
    A, y = np.array(rows_lat), np.array(y_lat)
    shape_priors = [(DELTA_REF_M, PRIOR_STD[0]), (1.0, PRIOR_STD[1]), (0.0, SHAPE_PRIOR_STD[0]),
                    (0.0, SHAPE_PRIOR_STD[1]), (0.0, SHAPE_PRIOR_STD[2])]
    shape_priors += [(0.0, SECOND_ORDER_PRIOR_STD)] * n2
    k = len(shape_priors)
    if force_term_se(A, y) <= FORCE_SE_MAX_M_PER_N:
        *shape, h = _ridge(A, y, {j - k - 1: p for j, p in
                                  enumerate(shape_priors + [(0.0, FORCE_PRIOR_STD)])})
    else:  # the onsets do not determine h: leave it at 0 (the fit without the force column)
        shape = _ridge(A[:, :-1], y, {j - k: p for j, p in enumerate(shape_priors)})
        h = 0.0
    c, *height = [float(xh[j]) for j in height_priors]
    a, b, e, f, g = shape[:5]
    return ProjectionCalibration(float(a), float(b), float(c), float(e), float(f), float(g),
                                 float(h), tuple(float(v) for v in shape[5:]) or (0.0,) * 5,
                                 tuple(float(v) for v in height) or (0.0,) * 4,
                                 height_lines=lines)


def force_term_se(A: np.ndarray, y: np.ndarray) -> float:
    """Standard error (m/N) of the force term ``h`` that the onsets alone give: the lateral
    design ``A`` (force column last) and offsets ``y`` (m) of :func:`fit_calibration`, fitted
    by plain least squares with every lateral term that varies (``h`` included; no priors, only
    a tiny ridge that keeps strings seen from one side well-posed); the scatter is the residual
    standard deviation of that fit about its degrees of freedom. ``inf`` when the onsets leave
    fewer than ``FORCE_MIN_DOF`` degrees of freedom (a string with one or two onsets has its
    line absorb them) or the force does not vary."""
    if A.shape[1] == 0 or np.ptp(np.abs(A[:, -1])) == 0.0:
        return float("inf")  # no spread of forces (e.g. onsets logged without one)
    A = A[:, np.linalg.norm(A, axis=0) > 1e-9]
    n, p = A.shape
    dof = n - p
    if dof < FORCE_MIN_DOF:
        return float("inf")
    info = A.T @ A + np.eye(p) * 1e-12
    x = np.linalg.solve(info, A.T @ y)
    sigma = float(np.sqrt(np.sum((A @ x - y) ** 2) / dof))
    var = float(np.linalg.inv(info)[-1, -1])
    return sigma * float(np.sqrt(var)) if var > 0 else float("inf")


def _ridge(A: np.ndarray, y: np.ndarray, priors: dict[int, tuple[float, float]]) -> list[float]:
    """Least squares ``A x = y`` (scatter ``ONSET_STD_M``) with Gaussian priors on some columns
    (``column: (mean, std)``); returns the prior columns' estimates in the order given."""
    x = _solve(A, y, priors)
    return [float(x[j]) for j in priors]


def _solve(A: np.ndarray, y: np.ndarray, priors: dict[int, tuple[float, float]]) -> np.ndarray:
    """Every column's estimate of :func:`_ridge`'s least squares (m or 1)."""
    extra_rows, extra_y = [], []
    for j, (mean, std) in priors.items():
        r = np.zeros(A.shape[1])
        r[j] = ONSET_STD_M / std
        extra_rows.append(r)
        extra_y.append(mean * ONSET_STD_M / std)
    # a tiny ridge on the line parameters keeps strings seen from one side only well-posed
    tiny = np.eye(A.shape[1]) * 1e-6
    M = np.vstack([A, np.array(extra_rows), tiny])
    v = np.r_[y, extra_y, np.zeros(A.shape[1])]
    x, *_ = np.linalg.lstsq(M, v, rcond=None)
    return x
