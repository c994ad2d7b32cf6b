"""Subcommands of `loco-vib`: each module has register(parser) and run(args) -> exit code."""
