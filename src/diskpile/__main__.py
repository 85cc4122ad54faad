"""``python -m diskpile``: the command line (see :mod:`diskpile.cli.main`).

Room: ``python -m diskpile``, the CLI's entry point. Imports ``cli.main``.
"""

import sys

from diskpile.cli.main import main

sys.exit(main())
