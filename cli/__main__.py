"""``python -m cli``: the ``penumbra`` command."""

import sys

from .main import main

sys.exit(main())
