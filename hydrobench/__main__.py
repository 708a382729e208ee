"""``python -m hydrobench``: the ``hydrobench`` command."""

import sys

from hydrobench.cli.main import main

sys.exit(main())
