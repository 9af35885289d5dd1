"""``python -m cartpole_rl`` is the ``cartpole-rl`` command."""

import sys

from cartpole_rl.cli import main

sys.exit(main())
