"""``python -m quadpath``: the command line (:mod:`quadpath.cli`)."""

import sys

from quadpath.cli import main

sys.exit(main())
