"""Console-script entry points: exit status 0 on success.

``acppo.evaluation.main`` returns its result dict (handy from Python); a console script that
pointed at it directly would hand that dict to ``sys.exit``, which prints it to stderr and
exits 1.
"""

from __future__ import annotations

from collections.abc import Sequence


def acppo_eval(argv: Sequence[str] | None = None) -> int:
    """``acppo-eval RUN_DIR [--episodes N] [--video PATH]``: see :mod:`acppo.evaluation`."""
    from acppo.evaluation import main

    main(None if argv is None else list(argv))
    return 0
