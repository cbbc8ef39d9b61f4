"""CLI subcommands: each module has ``register(subparsers)``; they only translate."""
