"""``python -m diskpile``: the command line (see :mod:`diskpile.cli.main`)."""

import sys

from diskpile.cli.main import main

sys.exit(main())
