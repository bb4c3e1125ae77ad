import sys

from clonemotion.cli import main

sys.exit(main())
