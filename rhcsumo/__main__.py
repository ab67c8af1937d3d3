import sys

from rhcsumo.cli import main

sys.exit(main())
