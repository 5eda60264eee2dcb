"""``python -m chomp_jax``: the ``chomp-jax`` command line."""

import sys

from chomp_jax.app.cli import main

sys.exit(main())
