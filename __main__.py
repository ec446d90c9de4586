"""``python -m gljmpa``: the command line (:mod:`gljmpa.app.cli`)."""

import sys

from gljmpa.app.cli import main

sys.exit(main())
