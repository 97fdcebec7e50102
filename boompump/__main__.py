import sys

from boompump.cli import main

sys.exit(main())
