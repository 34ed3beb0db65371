"""`python -m lcil ...` is the `lcil` command."""

from lcil.cli import app

app(prog_name="lcil")
