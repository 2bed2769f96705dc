"""``python -m cmr_kb``: the same as the ``cmr-kb`` command."""

import sys

from cmr_kb.cli import main

sys.exit(main())
