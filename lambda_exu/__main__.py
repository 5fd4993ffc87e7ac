import sys

from lambda_exu.cli import main

sys.exit(main())
