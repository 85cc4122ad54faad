"""Room: the command-line interface, one module per subcommand. Imports nothing of diskpile.

Room: the command-line interface, one module per subcommand. Imports nothing of diskpile.
"""
