"""``python -m nimc_toolbox.cli``: the same as the ``nimc`` command."""

import sys

from . import main

sys.exit(main())
