"""``python -m twosr_drake``: the ``twosr`` command line."""

import sys

from twosr_drake.cli import main

sys.exit(main())
