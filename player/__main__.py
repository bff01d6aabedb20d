"""``python -m player`` runs the command line."""

import sys

from player.apps.cli import main

sys.exit(main())
