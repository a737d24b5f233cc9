from __future__ import annotations

import sys

from clipswarm.cli import main

sys.exit(main())
