# For people who use pre-commit (`pre-commit install`): the checks of `make lint` on each commit.
# ruff's settings, and mypy's, are in pyproject.toml.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the ruff of .venv when this was written: the same version formats alike
    hooks:
      - id: ruff-check
        files: ^(src|tests|benchmarks|examples)/
      - id: ruff-format
        files: ^(src|tests|benchmarks|examples)/
  - repo: local
    hooks:
      # The venv's mypy (`make setup`), so that it sees lcil's dependencies and their types;
      # it checks the files named in pyproject.toml, not only the staged ones.
      - id: mypy
        name: mypy
        entry: .venv/bin/mypy
        language: system
        types: [python]
        pass_filenames: false
