"""The `handeye` command line (STYLE §10): one module per subcommand."""

__all__: list[str] = []
