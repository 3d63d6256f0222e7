"""``python -m symplane.cli``: the ``symplane`` command."""

from . import main

raise SystemExit(main())
