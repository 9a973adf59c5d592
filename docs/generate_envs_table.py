"""Regenerate the task table of docs/envs.md from the code: `python docs/generate_envs_table.py`.

The table sits between the BEGIN/END markers; `--check` exits non-zero when it is stale (a test
runs that). It is the one `python -m mamujoco_pz --markdown` prints (mamujoco_pz.listing).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

DOC = Path(__file__).with_name("envs.md")
BEGIN, END = "<!-- BEGIN TASK TABLE -->", "<!-- END TASK TABLE -->"


def table() -> str:
    warnings.simplefilter("ignore")
    from mamujoco_pz.listing import markdown_table, task_rows

    return markdown_table(task_rows())


def render(doc: str) -> str:
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table()}\n{END}{tail}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if docs/envs.md is stale")
    args = parser.parse_args()
    doc = DOC.read_text()
    new = render(doc)
    if args.check:
        if new != doc:
            print("docs/envs.md is stale: run python docs/generate_envs_table.py", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
