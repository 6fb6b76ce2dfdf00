# The checks of `make lint`, before each commit, with the project's own tools (the lint extra, in the
# environment that runs git): pip install pre-commit && pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi]
        require_serial: true
      - id: mypy
        name: mypy
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false  # the packages pyproject.toml names, whole
        require_serial: true
      - id: import-linter
        name: import-linter (the layers)
        entry: lint-imports --no-cache
        language: system
        files: ^(krang_dyn/|pyproject\.toml$)
        pass_filenames: false
        require_serial: true
