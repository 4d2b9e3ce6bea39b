"""``python -m flie_bt``: the flie-bt command."""

import sys

from flie_bt.cli import main

sys.exit(main())
