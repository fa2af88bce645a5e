"""Exact gradients of the direct method's inner model with respect to its decision vector.

Forward sensitivities: every node quantity ``q`` of :meth:`ArcLengthRide.evaluate
<halfpipe_cli.design.direct.ArcLengthRide.evaluate>` is carried with its derivatives
``∂q/∂z_k`` for every entry of the decision vector ``z = [ℓ, c, b]`` (the directions
form a leading axis of length ``len(z)``). The local derivatives of the model's
quantities (A, B, D, w at the start, σ'², σ'', λ/m, hκ, the air height, the pumping chain
rule; on real snow those of the grown model's arc-length form) are the emitted Jacobians
of ``generated/arclength_gradients.c`` (derived in ``codegen/arclength_gradients.py``);
this module only applies the chain rule through the
basis, the quadrature and the integrating factor, all of them linear::

    A(σ) = ∫₀^σ a,   I(σ) = ∫₀^σ B e^{−A},   w = e^{A} (w₀ + I)
    dA = ∫ da,       dI = ∫ (dB − B dA) e^{−A},   dw = w dA + e^{A} (dw₀ + dI)

where ``∫₀^σ f dσ = ∫₀^u f σ_u du`` also moves with σ_u = dσ/du, the length L = ℓH
times the slope φ' of the segment map (free breaks, ``segment_map`` in
:mod:`halfpipe_cli.design.direct`; κ = (π/2) Σ c_j B_j(u)/σ_u). No finite
differences: the result is exact up to rounding (tests/design/test_direct_gradients.py compares
it with central differences).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from halfpipe_cli.native.build import load_model


def _jacobian(name: str, inputs: tuple[np.ndarray, ...], params: tuple[float, ...]
              ) -> np.ndarray:
    """The emitted ``NAME_jacobian`` at every point: shape (outputs, inputs, *shape)."""
    shape = np.shape(inputs[0])
    points = np.stack([np.broadcast_to(v, shape).ravel() for v in inputs], axis=1)
    out = load_model().function(name + "_jacobian")(points, params)
    n_in = len(inputs)
    return out.T.reshape(out.shape[1] // n_in, n_in, *shape)


def _apply(jacobian: np.ndarray, row: int, tangents: tuple[np.ndarray | None, ...]
           ) -> np.ndarray:
    """Σ_j J[row, j] dq_j over the inputs' tangents (``None``: the input is fixed)."""
    total = 0.0
    for j, tangent in enumerate(tangents):
        if tangent is not None:
            total = total + jacobian[row, j][None] * tangent
    return total


class Sensitivities:
    """The inner model at one decision vector with its exact derivatives.

    ``values`` holds what :meth:`ArcLengthRide.evaluate` returns (for one row);
    ``tangents`` the derivatives of ``kappa, theta, x, y, h, h_sigma, w, load, kh`` with
    respect to every entry of z: arrays (len(z), panels, nodes).
    """

    def __init__(self, model: Any, z: np.ndarray) -> None:  # a direct.ArcLengthRide
        self.model = model
        self.z = np.asarray(z, dtype=float)
        self.values: dict[str, Any] = {}
        self.tangents: dict[str, np.ndarray] = {}
        self._geometry()
        self._pumping()
        self._state()

    # -- the chain rule, one step at a time ------------------------------------------

    def _cumulative(self, f: np.ndarray) -> np.ndarray:
        """∫₀^s f ds (unit length) for a batch f (k, panels, nodes)."""
        return self.model._cumulative(f, np.ones(len(f)))

    def _integral(self, f: np.ndarray, df: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """F = ∫₀^u f σ_u du and its tangents from the tangents df of f (and of σ_u)."""
        stretch, moving = self.values["stretch"], self._moving
        integrate = self.model._cumulative
        tangent = integrate(df, np.broadcast_to(stretch, (len(df), len(stretch))))
        tangent[moving] += integrate(np.broadcast_to(f, (len(moving), *f.shape)),
                                     self.tangents["stretch"][moving])
        return integrate(f[None], stretch[None])[0], tangent

    def _geometry(self) -> None:
        m, z = self.model, self.z
        layout, height = m.layout, m.height
        n_z = len(z)
        ell, c = z[0], z[layout.coefficients]
        length = ell * height
        stretch, d_stretch, sigma, d_sigma = self._segment_map()
        scale = ((math.pi / 2) / stretch)[:, None]
        shape = m.shape
        B, dB, IB = (a.reshape(*shape, -1) for a in (m._B, m._dB, m._IB))
        kappa = (B @ c) * scale
        kappa_s = (dB @ c) * scale / stretch[:, None]
        theta = (IB @ c) * (math.pi / 2)
        d_kappa = np.zeros((n_z, *shape))
        d_kappa_s = np.zeros_like(d_kappa)
        d_theta = np.zeros_like(d_kappa)
        relative = d_stretch[self._moving] / stretch[None]
        d_kappa[self._moving] = -kappa[None] * relative[:, :, None]
        d_kappa_s[self._moving] = -2 * kappa_s[None] * relative[:, :, None]
        d_kappa[layout.coefficients] = np.moveaxis(B, -1, 0) * scale
        d_kappa_s[layout.coefficients] = np.moveaxis(dB, -1, 0) * scale / stretch[:, None]
        d_theta[layout.coefficients] = np.moveaxis(IB, -1, 0) * (math.pi / 2)
        self.values.update(length=length, stretch=stretch, kappa=kappa, kappa_s=kappa_s,
                           theta=theta, sigma=sigma)
        self.tangents.update(stretch=d_stretch)
        x, d_x = self._integral(np.cos(theta), -np.sin(theta)[None] * d_theta)
        y, d_y = self._integral(np.sin(theta), np.cos(theta)[None] * d_theta)
        self.values.update(x=x, y=y)
        self.tangents.update(kappa=d_kappa, kappa_s=d_kappa_s, theta=d_theta, x=d_x, y=d_y,
                             sigma=d_sigma)

    def _segment_map(self) -> tuple[np.ndarray, ...]:
        """σ_u per panel and σ at the nodes, with their tangents (ℓ and the free breaks
        move them: σ = ℓH φ(u), φ linear on each segment from p_{j−1} to p_j)."""
        m, z = self.model, self.z
        layout = m.layout
        stretch, sigma = (a[0] for a in m.stretch(z[None]))
        d_stretch = np.zeros((len(z), len(stretch)))
        d_sigma = np.zeros((len(z), *m.shape))
        d_stretch[0] = stretch / z[0]
        d_sigma[0] = sigma / z[0]
        self._moving = np.concatenate([[0], np.arange(len(z))[layout.breaks]]).astype(int)
        length = z[0] * m.height
        segment, widths = m._segment, m._unit_widths
        starts = np.concatenate([[0.0], layout.unit_breaks])
        # Within segment j, φ = p_{j−1} + (u − u_{j−1}) (p_j − p_{j−1})/w_j.
        fraction = (m.s - starts[segment][:, None]) / widths[segment][:, None]
        for k, row in enumerate(np.arange(len(z))[layout.breaks]):
            right, left = segment == k, segment == k + 1  # p_k ends segment k, starts k+1
            d_stretch[row, right] = length / widths[k]
            d_stretch[row, left] = -length / widths[k + 1]
            d_sigma[row, right] = length * fraction[right]
            d_sigma[row, left] = length * (1 - fraction[left])
        return stretch, d_stretch, sigma, d_sigma

    def _pumping(self) -> None:
        m, v, t = self.model, self.values, self.tangents
        if m.layout.pump_degree:
            self._optimised_pumping()
            return
        columns = m.pumping.evaluate(v["y"].ravel(), v["sigma"].ravel())
        h, h_y, h_yy, h_yyy, _, h_s, h_ss, h_ys = (columns[:, i].reshape(m.shape)
                                                   for i in range(8))
        third = _third_partials(m.pumping, v["y"], v["sigma"])
        h_yys, h_yss, h_sss = third if third is not None else (0.0, 0.0, 0.0)
        dy, ds = t["y"], t["sigma"]
        chain_inputs = (v["theta"], v["kappa"], h_y, h_yy, h_ys, h_s, h_ss)
        slopes = load_model().function("pumping_chain")(
            np.stack([np.broadcast_to(q, m.shape).ravel() for q in chain_inputs], axis=1))
        jac = _jacobian("pumping_chain", chain_inputs, ())
        tangents = (t["theta"], t["kappa"], h_yy * dy + h_ys * ds, h_yyy * dy + h_yys * ds,
                    h_yys * dy + h_yss * ds, h_ys * dy + h_ss * ds, h_yss * dy + h_sss * ds)
        v.update(h=h, h_sigma=slopes[:, 0].reshape(m.shape),
                 h_sigma2=slopes[:, 1].reshape(m.shape))
        t.update(h=h_y * dy + h_s * ds, h_sigma=_apply(jac, 0, tangents),
                 h_sigma2=_apply(jac, 1, tangents))

    def _optimised_pumping(self) -> None:
        m, v, t, z = self.model, self.values, self.tangents, self.z
        layout, ell = m.layout, z[0]
        b = m.pump_full(z[layout.pump])[0]
        length = v["length"]
        P = [p.reshape(*m.shape, -1) for p in m._P]
        v.update(h=P[0] @ b, h_sigma=(P[1] @ b) / length, h_sigma2=(P[2] @ b) / length**2)
        zeros = np.zeros((len(z), *m.shape))
        d_h, d_hs, d_hss = zeros.copy(), zeros.copy(), zeros.copy()
        d_hs[0] = -v["h_sigma"] / ell
        d_hss[0] = -2 * v["h_sigma2"] / ell
        d_h[layout.pump] = np.moveaxis(P[0][..., 1:], -1, 0)
        d_hs[layout.pump] = np.moveaxis(P[1][..., 1:], -1, 0) / length
        d_hss[layout.pump] = np.moveaxis(P[2][..., 1:], -1, 0) / length**2
        t.update(h=d_h, h_sigma=d_hs, h_sigma2=d_hss)

    def _state(self) -> None:
        m, v, t = self.model, self.values, self.tangents
        g, params = m.g, m.parameters
        coefficient_inputs = m.coefficient_inputs(v)
        coefficient_tangents = m.coefficient_inputs(t)
        a, rhs = m._emitted(m.coefficient_function, coefficient_inputs, params)[:2]
        jac = _jacobian(m.coefficient_function, coefficient_inputs, params)
        A, dA = self._integral(a, _apply(jac, 0, coefficient_tangents))
        capped = A >= 50.0
        A = np.minimum(A, 50.0)
        dA = np.where(capped[None], 0.0, dA)
        start = (v["kappa"][0, 0], v["h"][0, 0], v["h_sigma"][0, 0], m.v0)
        w0 = m._emitted("arc_length_start", tuple(np.atleast_1d(q) for q in start),
                        m.start_parameters)[0][0]
        jac_start = _jacobian("arc_length_start", tuple(np.atleast_1d(q) for q in start),
                              m.start_parameters)[..., 0]
        d_w0 = sum(jac_start[0, j] * t[k][:, 0, 0]
                   for j, k in enumerate(("kappa", "h", "h_sigma")))
        decay = np.exp(-A)
        d_rhs = _apply(jac, 1, coefficient_tangents)
        integral, d_integral = self._integral(rhs * decay, (d_rhs - rhs[None] * dA) * decay)
        w = np.exp(A) * (w0 + integral)
        d_w = w[None] * dA + np.exp(A)[None] * (d_w0[:, None, None] + d_integral)
        state_inputs = (v["theta"], v["kappa"], v["kappa_s"], v["h"], v["h_sigma"],
                        v["h_sigma2"], w)
        state_tangents = (t["theta"], t["kappa"], t["kappa_s"], t["h"], t["h_sigma"],
                          t["h_sigma2"], d_w)
        _, _, force, kh, air = m._emitted(m.state_function, state_inputs, params)
        jac_state = _jacobian(m.state_function, state_inputs, params)
        v.update(w=w, load=force / g, kh=kh, air=air[-1, -1])
        t.update(w=d_w, load=_apply(jac_state, 2, state_tangents) / g,
                 kh=_apply(jac_state, 3, state_tangents),
                 air=_apply(jac_state, 4, state_tangents)[:, -1, -1])


def _third_partials(pumping, y: np.ndarray, sigma: np.ndarray):
    """``h_yys, h_yss, h_sss`` of a law that depends on the arc length s (``None`` for
    h = h(y), where they vanish): the law's ∂h/∂s compiled as a law of its own."""
    if not pumping.depends_on_arc_length:
        return None
    from halfpipe_cli.native.build import user_function

    expression = pumping.expression

    def build(name: str):
        import sympy as sp

        from codegen import notation as n
        from codegen.pumping import pumping_function

        rate = sp.diff(expression.to_sympy(), n.pump_s)
        return [pumping_function(name, f"d/ds of the pumping law h = {expression.text}",
                                 rate, [])]

    native = user_function("pump_rate", expression.key, build)
    columns = native(np.column_stack([y.ravel(), sigma.ravel()]), np.zeros(0))
    # Of g = ∂h/∂s: g_yy = h_yys, g_ys = h_yss, g_ss = h_sss.
    return tuple(columns[:, i].reshape(y.shape) for i in (2, 7, 6))
