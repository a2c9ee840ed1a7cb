"""``python -m amot_mj.commands``: the same as the ``amot-mj`` console script."""

import sys

from amot_mj.commands import main

sys.exit(main())
