"""The design problem: the direct shape optimiser and its exact sensitivities (`direct`,
`direct_gradients`), Pareto fronts (`tradeoff`), the paper's Euler-Lagrange route
(`variational`), the `optimise` verb (`optimisation`) and `derive` (`derivation`: the
compiled model and the torque functional's Taylor data)."""
