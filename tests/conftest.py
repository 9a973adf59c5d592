"""Shared test configuration: headless rendering defaults and quiet references."""

import os
import sys
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")
# Tests import helpers that live beside them (tests/mamujoco_pz/equivalence.py).
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "mamujoco_pz"))
warnings.filterwarnings("ignore", message=".*AdroitHand.*")
