"""python -m learner: the `learner` command."""

import sys

from learner.cli import main

sys.exit(main())
