"""`python -m workbook COMMAND`: the command line (see workbook.cli)."""
from .cli import main

raise SystemExit(main())
