"""`python -m lcil.cli ...` is the `lcil` command."""

from lcil.cli import app

app(prog_name="lcil")
