"""``python -m combistab.scenarios`` runs the ``combistab`` command line."""

import sys

from ._cli import main

sys.exit(main())
