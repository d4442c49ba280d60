"""``python -m acn_mw …`` is ``acn …``."""

import sys

from acn_mw.commands import main

sys.exit(main())
