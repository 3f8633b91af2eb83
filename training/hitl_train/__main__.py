"""``python -m hitl_train`` is ``hitl-train``."""

import sys

from .cli import main

sys.exit(main())
