"""Tests import the package from this checkout (``python -m pytest`` from training/ puts it first on
sys.path) and the synthetic exports from beside them."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
