import sys

from twinlift.cli import main

sys.exit(main())
