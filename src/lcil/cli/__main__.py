"""`python -m lcil.cli ...` is the `lcil` command."""

from lcil.cli.commands import app

app()
