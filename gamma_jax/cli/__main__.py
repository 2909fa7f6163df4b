"""`python -m gamma_jax.cli ...` (the same as the `gamma-jax` console script)."""

import sys

from gamma_jax.cli import main

sys.exit(main())
