"""`python -m boompump`: the command line (`boompump.cli.main`)."""

import sys

from boompump.cli import main

sys.exit(main())
