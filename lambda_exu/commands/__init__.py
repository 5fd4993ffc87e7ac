"""Subcommands of ``lambda-exu``; see :mod:`lambda_exu.cli`."""
