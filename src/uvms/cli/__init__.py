"""Extra CLI subcommands: each module here defines ``register(subparsers)``."""
