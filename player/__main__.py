"""``python -m player`` runs the command line."""

import sys

from player.apps.launch import main

sys.exit(main())
