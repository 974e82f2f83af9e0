"""CLI subcommands: each module here defines ``register(subparsers)`` that adds one
subcommand whose ``func(args) -> int`` runs it. mission/cli.py discovers them all."""
