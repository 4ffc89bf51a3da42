import sys

from massprops_env.cli import main

sys.exit(main())
