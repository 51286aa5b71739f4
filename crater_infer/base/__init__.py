"""The package's base layer, below the physics: atomic, checksummed writes of results
(``atomic``), the sampling options and their defaults (``options``), the check of a prior's
specification (``prior_spec``), JAX's float64 and compiled-program cache (``config``) and
where the bundled data lives (``paths``)."""
