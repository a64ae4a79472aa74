"""`python -m parabot_control.bag`: the command line (see cli.py)."""

from .cli import main

raise SystemExit(main())
