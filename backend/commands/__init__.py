"""Subcommands of ``rtm``; each module exposes ``register(subparsers)``."""
