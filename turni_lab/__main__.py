"""``python -m turni_lab`` is the ``turni`` command."""

import sys

from turni_lab import main

sys.exit(main())
