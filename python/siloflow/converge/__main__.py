"""``python -m siloflow.converge SCENE --out DIR``: the same as ``siloflow converge``."""

import sys

from siloflow.converge.cli import main

sys.exit(main())
