"""python -m retarget: the CLI."""

from .cli import main

raise SystemExit(main())
