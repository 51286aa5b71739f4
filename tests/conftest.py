import crater_infer  # noqa: F401  (switches JAX to float64 before any test builds arrays)
