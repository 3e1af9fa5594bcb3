"""Subcommands of `evarobot`: one module each with `HELP`, `add_arguments(parser)` and `run(args) -> int`."""
