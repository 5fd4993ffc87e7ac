"""``python -m lambda_exu``: the same as the ``lambda-exu`` command."""

import sys

from lambda_exu.cli import main

if __name__ == "__main__":
    sys.exit(main())
