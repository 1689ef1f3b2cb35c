"""``python -m softprio`` is the ``softprio`` command."""

import sys

from softprio.cli import main

sys.exit(main())
