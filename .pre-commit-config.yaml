# The checks .ci/run makes, before each commit: pre-commit install (once, with pre-commit
# from PyPI), then every commit is linted, formatted and type-checked.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, jupyter]
      - id: ruff-format
        name: ruff format
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, jupyter]
      - id: mypy
        name: mypy (the whole package)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
