"""``python -m crater_infer.cli``: the ``crater-infer`` command."""

import sys

from .main import main

sys.exit(main())
