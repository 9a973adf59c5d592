"""``python -m mamujoco_pz``: list the registered tasks (see :mod:`mamujoco_pz.listing`)."""

import sys

from mamujoco_pz.listing import main

if __name__ == "__main__":
    sys.exit(main())
