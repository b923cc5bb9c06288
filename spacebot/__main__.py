import sys

from spacebot.cli import main

sys.exit(main())
