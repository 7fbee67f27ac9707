"""`python -m handeye`."""

from handeye.cli.main import main

raise SystemExit(main())
