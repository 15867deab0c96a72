#!/usr/bin/env python3
"""Strip notebook outputs for committing.

Every code cell loses its outputs and execution count, except the cells
marked `# NBVAL_CHECK_OUTPUT`: nbval compares those with what they print, so
they keep their text output (never images). With --execute the notebooks
are first run in quick mode, to refresh those outputs.

    python .ci/strip_notebooks.py [--execute] [notebooks/*.ipynb]
"""
import argparse
import os
import sys
from pathlib import Path

import nbformat

MARK = "# NBVAL_CHECK_OUTPUT"


def strip(nb):
    count = 0
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        if MARK in cell.source:
            count += 1
            cell.execution_count = count
            cell.outputs = [o for o in cell.outputs if o.output_type == "stream"]
        else:
            cell.outputs = []
            cell.execution_count = None
        cell.metadata.pop("execution", None)
    nb.metadata.pop("widgets", None)
    return nb


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--execute", action="store_true", help="run each notebook (quick mode) first")
    parser.add_argument("paths", nargs="*", type=Path)
    args = parser.parse_args(argv)
    paths = args.paths or sorted(Path(__file__).resolve().parent.parent.joinpath("notebooks").glob("*.ipynb"))
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        checked = any(c.cell_type == "code" and MARK in c.source for c in nb.cells)
        if args.execute and checked:  # only the checked cells keep outputs, so only they need a run
            from nbclient import NotebookClient
            os.environ["WORKBOOK_QUICK"] = "1"
            # A short per-cell timeout: nbclient can wait out its timeout on an Output widget (nbclient #312);
            # the notebooks use none (workbook.view.live), and tests/test_notebook_execution.py checks it.
            NotebookClient(nb, timeout=120, allow_errors=True, resources={"metadata": {"path": str(path.parent)}}).execute()
        nbformat.write(strip(nb), path)
        print(f"stripped {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
