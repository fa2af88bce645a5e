"""The forward problem: one ride (`ride`: the native and scipy drivers, `Outcome`), the
`simulate` verb with its checks and warnings (`simulation`), the summary numbers of a
ride (`summary`), rides prepared once and ridden many times (`batch`) and sweeps
(`sweep`)."""
