"""The forward models against an independent NumPy/SciPy transcription of physics.md §1–3.

The transcription below is written from the notes, not from ``codegen``: the CoM path
``P(σ) = φ + hN`` and its derivatives are built from ``dT/dσ = κN``, ``dN/dσ = −κT``
(so the closed forms of physics.md §1 are checked on the way), the paper model is the
torque balance of its eq. 3 about O with vectors (``R × p'' = R × (g⃗_used + F_c/m)``,
``F_c = m|p'|²κ_p N_p``), and the exact model is Newton's law ``p'' = g⃗ + (λ/m)N`` solved
as a 2×2 linear system for (σ'', λ/m). Only the ramp geometry (x, y, θ, κ, κ_σ) is taken
from halfpipe's ramp objects; the pumping law h(y) is evaluated here.

Junctions (docs/forward.md): the paper model keeps ``R × p'`` (angular momentum about
O), the exact model the CoM velocity along the ramp tangent T.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from halfpipe_cli.forward.ride import Curvature, ExactModel, Gravity, PaperModel, ScipyIntegrator
from halfpipe_cli.forward.simulation import ride, simulate
from halfpipe_cli.model.pumping import Pumping
from halfpipe_cli.model.ramps import CurvatureRamp, QuarterPipe, Ramp

G = 9.81
TOL = {"rtol": 1e-12, "atol": 1e-12}
ROTATE = np.array([[0.0, -1.0], [1.0, 0.0]])  # M: rotation by +π/2
VARIANTS = [(c, g) for c in Curvature for g in Gravity]
VARIANT_IDS = [f"{c.value}-{g.value}" for c, g in VARIANTS]

# h(y) and its first two y-derivatives.
HeightLaw = Callable[[float], tuple[float, float, float]]


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def arctan_law(offset: float, amplitude: float, steepness: float,
               y_mid: float) -> HeightLaw:
    """h = offset + amplitude·atan(steepness·(y − y_mid))/π (the ``paper`` strategy's form)."""

    def law(y: float) -> tuple[float, float, float]:
        z = steepness * (y - y_mid)
        slope = amplitude * steepness / (math.pi * (1 + z * z))
        return (offset + amplitude * math.atan(z) / math.pi, slope,
                -2 * z * steepness * slope / (1 + z * z))

    return law


def stand_up_law(h1: float, h2: float, y1: float, y2: float) -> HeightLaw:
    """h1 + (h2 − h1) S((y − y1)/(y2 − y1)), S(z) = 35z⁴ − 84z⁵ + 70z⁶ − 20z⁷ on [0, 1]."""
    span = y2 - y1

    def law(y: float) -> tuple[float, float, float]:
        z = (y - y1) / span
        if z <= 0.0:
            return h1, 0.0, 0.0
        if z >= 1.0:
            return h2, 0.0, 0.0
        s = 35 * z**4 - 84 * z**5 + 70 * z**6 - 20 * z**7
        ds = 140 * z**3 - 420 * z**4 + 420 * z**5 - 140 * z**6
        dds = 420 * z**2 - 1680 * z**3 + 2100 * z**4 - 840 * z**5
        return h1 + (h2 - h1) * s, (h2 - h1) * ds / span, (h2 - h1) * dds / span**2

    return law


@dataclass(frozen=True)
class Local:
    """The feet frame and the CoM path at one feet arc length σ (physics.md §1)."""

    tangent: np.ndarray
    normal: np.ndarray
    com: np.ndarray      # p = φ + hN
    p_s: np.ndarray      # P_σ
    p_ss: np.ndarray     # P_σσ
    h: float
    h_s: float
    kappa: float


def local(ramp: Ramp, segment: int, sigma: float, law: HeightLaw) -> Local:
    """Geometry from the ramp object (u = σ for arc-length ramps); h, P_σ, P_σσ here."""
    pt = ramp.evaluate(ramp.u_start + sigma, segment)
    x, y, theta = float(pt.x[0]), float(pt.y[0]), float(pt.theta[0])
    kappa, kappa_s = float(pt.kappa[0]), float(pt.kappa_s[0])
    tangent = np.array([math.cos(theta), math.sin(theta)])
    normal = ROTATE @ tangent
    # Frenet rules: T' = κN, N' = −κT, N'' = −κ_σT − κ²N; along the ramp y' = sin θ.
    d_normal = -kappa * tangent
    dd_normal = -kappa_s * tangent - kappa**2 * normal
    d_tangent = kappa * normal
    h, h_y, h_yy = law(y)
    h_s = h_y * tangent[1]
    h_ss = h_yy * tangent[1] ** 2 + h_y * kappa * tangent[0]
    com = np.array([x, y]) + h * normal
    p_s = tangent + h_s * normal + h * d_normal
    p_ss = d_tangent + h_ss * normal + 2 * h_s * d_normal + h * dd_normal
    return Local(tangent, normal, com, p_s, p_ss, h, h_s, kappa)


def paper_accel(L: Local, rate: float, origin: np.ndarray, curvature: Curvature,
                gravity: Gravity) -> float:
    """σ'' from eq. 3: R × F_g + R × F_c = m R × p'', p'' = P_σσ σ'² + P_σ σ''."""
    radius = L.com - origin
    velocity = L.p_s * rate
    speed = float(np.hypot(*velocity))
    g_vec = np.array([0.0, -G])
    if gravity is Gravity.FULL:
        g_used = g_vec
    else:  # only the part of gravity along the CoM path
        along = L.p_s / float(np.hypot(*L.p_s))
        g_used = float(g_vec @ along) * along
    if curvature is Curvature.APPROX:  # its eq. 2: ρ_p ≈ (ρ − h) − ½ρh_σ²
        kappa_p = L.kappa / (1 - L.h * L.kappa - 0.5 * L.h_s**2)
    else:
        kappa_p = cross(L.p_s, L.p_ss) / float(np.hypot(*L.p_s)) ** 3
    normal_p = ROTATE @ velocity / speed
    centripetal = speed**2 * kappa_p * normal_p  # F_c / m
    torque = cross(radius, g_used + centripetal)
    return (torque - rate**2 * cross(radius, L.p_ss)) / cross(radius, L.p_s)


def exact_accel(L: Local, rate: float) -> tuple[float, float]:
    """σ'' and λ/m from p'' = g⃗ + (λ/m)N: solve P_σ σ'' − N λ/m = g⃗ − P_σσ σ'²."""
    matrix = np.column_stack([L.p_s, -L.normal])
    rhs = np.array([0.0, -G]) - L.p_ss * rate**2
    accel, lam = np.linalg.solve(matrix, rhs)
    return float(accel), float(lam)


@dataclass
class Transcribed:
    """A transcribed ride: one dense solution per segment, the time to the lip."""

    pieces: list
    t_lip: float

    def state(self, t: np.ndarray, segment: np.ndarray) -> np.ndarray:
        """(σ, σ') at times ``t`` on ``segment`` (each side of a junction its own)."""
        return np.array([self.pieces[k](tk) for tk, k in zip(t, segment)])


def transcribe(ramp: Ramp, law: HeightLaw, v0: float, model: ExactModel | PaperModel,
               t_max: float = 5.0) -> Transcribed:
    """Integrate the transcription with solve_ivp (DOP853, rtol = atol = 1e-12), one call
    per segment, applying the junction rule of the model between segments."""
    edges = [ramp.u_start, *ramp.junctions, ramp.u_end]
    arc = [e - ramp.u_start for e in edges]
    paper = isinstance(model, PaperModel)
    origin = np.array(model.origin) if paper else None

    def accel(segment: int, sigma: float, rate: float) -> float:
        L = local(ramp, segment, sigma, law)
        if paper:
            return paper_accel(L, rate, origin, model.curvature, model.gravity)
        return exact_accel(L, rate)[0]

    start = local(ramp, 0, 0.0, law)
    y = np.array([0.0, v0 / float(np.hypot(*start.p_s))])  # CoM speed v0 at the start
    t, pieces = 0.0, []
    for segment in range(len(edges) - 1):
        def end(_t, state, at=arc[segment + 1]):
            return state[0] - at
        end.terminal, end.direction = True, 1.0
        sol = solve_ivp(lambda _t, s, k=segment: [s[1], accel(k, s[0], s[1])], (t, t_max),
                        y, method="DOP853", events=end, dense_output=True, **TOL)
        assert sol.status == 1, f"segment {segment} did not reach its end"
        pieces.append(sol.sol)
        t, y = float(sol.t_events[0][0]), sol.y_events[0][0].copy()
        if segment < len(edges) - 2:  # the junction rule
            before = local(ramp, segment, y[0], law)
            after = local(ramp, segment + 1, y[0], law)
            if paper:  # R × p' continuous (R is: the CoM does not jump)
                y[1] *= cross(before.com - origin, before.p_s) / cross(
                    after.com - origin, after.p_s)
            else:  # T · p' continuous (T is)
                y[1] *= float(before.tangent @ before.p_s) / float(after.tangent @ after.p_s)
    return Transcribed(pieces, t)


def worst_relative(tr, ours: Transcribed) -> tuple[float, float]:
    """Max |Δσ| and |Δσ'| over the whole trajectory, relative to max |σ| and max |σ'|."""
    mine = ours.state(tr.t, tr.segment)
    return (float(np.max(np.abs(mine[:, 0] - tr.s)) / np.max(np.abs(tr.s))),
            float(np.max(np.abs(mine[:, 1] - tr.ds_dt)) / np.max(np.abs(tr.ds_dt))))


# --- 1. a smooth single-segment ramp with varying h -----------------------------------

#: κ(σ) = 0.05 + 0.1σ − 0.01σ² on [0, 5] m: κ_σ ≠ 0 everywhere, no junction.
SMOOTH = dict(breaks=[0.0, 5.0], coefficients=[[0.05, 0.1, -0.01]])
SMOOTH_ORIGIN = (-1.0, 6.0)  # not at any centre of curvature
SMOOTH_V0 = 8.0
#: h from 0.59 m (feet at y = 0) to 1.01 m (at the lip, feet at y = 2.0 m); |h_σ| to 0.25.
SMOOTH_PUMPING = {"offset": 0.8, "amplitude": 0.6, "steepness": 2.0, "y_mid": 1.0}
SMOOTH_LAW = arctan_law(**SMOOTH_PUMPING)


@pytest.fixture(scope="module")
def smooth_ramp() -> CurvatureRamp:
    ramp = CurvatureRamp(**SMOOTH)
    assert ramp.junctions == ()
    return ramp


@pytest.mark.parametrize(("curvature", "gravity"), VARIANTS, ids=VARIANT_IDS)
def test_paper_model_matches_its_transcription_with_varying_h(smooth_ramp, curvature,
                                                              gravity):
    """Eq. 3 about an O off every centre of curvature, with h = h(y) varying along a
    ramp of varying κ: σ(t) and σ'(t) equal an independent transcription of the torque
    balance (each variant of κ_p and of the gravity torque)."""
    model = PaperModel(SMOOTH_ORIGIN, curvature, gravity)
    result = ride(smooth_ramp, Pumping.named("paper", SMOOTH_PUMPING), model, v0=SMOOTH_V0,
                  integrator=ScipyIntegrator(**TOL), t_max=5.0)
    assert result.reached_lip
    tr = result.trajectory
    assert np.ptp(tr.h) > 0.15 and np.max(np.abs(tr.extras["h_s"])) > 0.1  # h varies
    assert np.min(np.abs(tr.extras["lever_ratio"])) > 0.3  # far from singular
    ours = transcribe(smooth_ramp, SMOOTH_LAW, SMOOTH_V0, model)
    assert result.time_to_lip == pytest.approx(ours.t_lip, rel=1e-10)
    sigma_error, rate_error = worst_relative(tr, ours)
    assert sigma_error < 1e-9 and rate_error < 1e-9


def test_exact_model_matches_newtons_law_with_varying_h(smooth_ramp):
    """The exact model on the same ride equals p'' = g⃗ + (λ/m)N solved directly, and
    its normal force is that λ."""
    result = ride(smooth_ramp, Pumping.named("paper", SMOOTH_PUMPING), ExactModel(),
                  v0=SMOOTH_V0, integrator=ScipyIntegrator(**TOL), t_max=5.0)
    assert result.reached_lip
    tr = result.trajectory
    ours = transcribe(smooth_ramp, SMOOTH_LAW, SMOOTH_V0, ExactModel())
    assert result.time_to_lip == pytest.approx(ours.t_lip, rel=1e-10)
    sigma_error, rate_error = worst_relative(tr, ours)
    assert sigma_error < 1e-9 and rate_error < 1e-9
    lam = np.array([exact_accel(local(smooth_ramp, 0, s, SMOOTH_LAW), r)[1]
                    for s, r in zip(tr.s, tr.ds_dt)])
    mass = result.parameters["rider"]["mass"]
    assert np.max(np.abs(tr.normal_force / mass - lam)) < 1e-9 * np.max(np.abs(lam))


# --- 2. the junction rules as invariants -----------------------------------------------

JUNCTION_RAMP = (3.5, 1.0, 1.5)  # radius, flat, vert
JUNCTION_PUMPING = {"h1": 0.7, "h2": 1.0, "y1": 2.0, "y2": 4.5}  # stands up over the vert
JUNCTION_ORIGIN = (-2.0, 6.0)


def _junction_rows(tr) -> list[int]:
    """Row i of each junction: rows i and i + 1 are its two sides (same t)."""
    rows = [i for i in np.flatnonzero(np.diff(tr.segment) == 1) if tr.t[i] == tr.t[i + 1]]
    assert len(rows) == 2  # flat → arc, arc → vert
    return rows


@pytest.mark.parametrize("gravity", list(Gravity))
def test_paper_junction_keeps_angular_momentum_about_the_origin(gravity):
    """Eq. 3 balances finite torques about O, so m R × p' cannot jump where κ does:
    R × p' is the same on both sides of each junction, also where h_σ ≠ 0 (arc → vert,
    where the CoM path has a corner and |p'| and T·p' do jump)."""
    pumping = Pumping.named("stand-up", JUNCTION_PUMPING)
    model = PaperModel(JUNCTION_ORIGIN, Curvature.APPROX, gravity)
    result = ride(QuarterPipe(*JUNCTION_RAMP), pumping, model, v0=12.0, contact="bilateral",
                  integrator=ScipyIntegrator(**TOL))
    assert result.reached_lip
    tr = result.trajectory
    rows = _junction_rows(tr)
    origin = np.array(JUNCTION_ORIGIN)
    for i in rows:
        momentum = [cross(np.array([tr.com_x[j], tr.com_y[j]]) - origin,
                          np.array([tr.com_vx[j], tr.com_vy[j]])) for j in (i, i + 1)]
        assert momentum[1] == pytest.approx(momentum[0], rel=1e-9)
    # At arc → vert h_σ ≠ 0, so this rule is not |p'| continuity: the check has teeth.
    i = rows[1]
    assert abs(tr.extras["h_s"][i]) > 0.05
    assert abs(tr.speed[i + 1] / tr.speed[i] - 1) > 1e-3
    # The same rule, from the transcription's geometry: σ'₊/σ'₋ = (R × P_σ)₋/(R × P_σ)₊.
    law = stand_up_law(**JUNCTION_PUMPING)
    ramp = QuarterPipe(*JUNCTION_RAMP)
    for k, i in enumerate(rows):
        before, after = (local(ramp, k + side, tr.s[i], law) for side in (0, 1))
        expected = cross(before.com - origin, before.p_s) / cross(after.com - origin,
                                                                   after.p_s)
        assert tr.ds_dt[i + 1] / tr.ds_dt[i] == pytest.approx(expected, rel=1e-12)


def test_exact_junction_keeps_the_velocity_along_the_ramp():
    """The ramp can only push along N, so its junction impulse is normal: T·p', i.e.
    (1 − hκ)σ', is continuous (docs/forward.md, Junctions); R × p' about an arbitrary O
    is not (the impulse has a torque there)."""
    pumping = Pumping.named("stand-up", JUNCTION_PUMPING)
    result = ride(QuarterPipe(*JUNCTION_RAMP), pumping, ExactModel(), v0=12.0,
                  contact="bilateral", integrator=ScipyIntegrator(**TOL))
    assert result.reached_lip
    tr = result.trajectory
    rows = _junction_rows(tr)
    x = tr.extras
    origin = np.array(JUNCTION_ORIGIN)
    for i in rows:
        along = [math.cos(x["theta"][j]) * tr.com_vx[j] + math.sin(x["theta"][j]) * tr.com_vy[j]
                 for j in (i, i + 1)]
        assert along[1] == pytest.approx(along[0], rel=1e-12)
        rule = [(1 - x["h"][j] * x["kappa"][j]) * tr.ds_dt[j] for j in (i, i + 1)]
        assert rule[1] == pytest.approx(rule[0], rel=1e-12)
    i = rows[1]
    momentum = [cross(np.array([tr.com_x[j], tr.com_y[j]]) - origin,
                      np.array([tr.com_vx[j], tr.com_vy[j]])) for j in (i, i + 1)]
    assert abs(momentum[1] / momentum[0] - 1) > 1e-3


# --- 3. the paper-vs-exact difference on the default scenario --------------------------

DEFAULT_LAW = stand_up_law(0.7, 1.0, 0.0, 3.0)
#: docs/forward.md, "Where the paper's model departs", item 3 (exit speeds, m/s).
DOCUMENTED = {"exact": 5.867, "approx-full": 4.384, "exact-full": 4.333,
              "approx-tangential": 4.097, "exact-tangential": 4.032}


@pytest.fixture(scope="module")
def default_exact():
    """The default scenario's exact ride (halfpipe) and its transcription."""
    ramp = QuarterPipe(3.5, 0.0, 0.5)
    ours = transcribe(ramp, DEFAULT_LAW, 9.0, ExactModel())
    return ramp, ours


@pytest.mark.parametrize(("curvature", "gravity"), VARIANTS, ids=VARIANT_IDS)
def test_paper_minus_exact_on_the_default_scenario_is_pinned(default_exact, curvature,
                                                            gravity):
    """With pumping (the default stand-up, O at the circle's centre) the paper rider is
    slower than the exact one by an amount fixed by the two transcriptions: exit speed,
    time to the lip and their paper − exact differences agree to 1e-9."""
    ramp, exact_ours = default_exact
    both = simulate(model="both", curvature=curvature.value, gravity=gravity.value,
                    integrator=ScipyIntegrator(**TOL))
    assert both["paper"].parameters["model"]["origin"] == [0.0, 3.5]
    paper_ours = transcribe(ramp, DEFAULT_LAW, 9.0,
                            PaperModel((0.0, 3.5), curvature, gravity))

    def exit_speed(ours: Transcribed) -> float:
        sigma, rate = ours.pieces[-1](ours.t_lip)
        return rate * float(np.hypot(*local(ramp, ramp.segments - 1, sigma,
                                            DEFAULT_LAW).p_s))

    for name, ours in (("exact", exact_ours), ("paper", paper_ours)):
        assert both[name].time_to_lip == pytest.approx(ours.t_lip, rel=1e-10)
        assert both[name].exit.speed == pytest.approx(exit_speed(ours), rel=1e-9)
        sigma_error, rate_error = worst_relative(both[name].trajectory, ours)
        assert sigma_error < 1e-9 and rate_error < 1e-9
    difference = both.differences()
    expected = exit_speed(paper_ours) - exit_speed(exact_ours)
    assert difference["exit_speed"] == pytest.approx(expected, rel=1e-8)
    assert difference["time_to_lip"] == pytest.approx(paper_ours.t_lip - exact_ours.t_lip,
                                                      rel=1e-8)
    assert expected < -1.4  # the paper rider loses about 1.5 m/s of exit speed
    # ... and the table in docs/forward.md says so.
    key = f"{curvature.value}-{gravity.value}"
    assert exit_speed(exact_ours) == pytest.approx(DOCUMENTED["exact"], abs=5e-4)
    assert exit_speed(paper_ours) == pytest.approx(DOCUMENTED[key], abs=5e-4)
