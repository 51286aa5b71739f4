"""One module per command of ``crater-infer`` (see :mod:`crater_infer.cli.main`)."""
