# pre-commit install  (then every commit runs these; `pre-commit run --all-files` by hand)
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: layers
        name: imports follow the layers (docs/architecture.md)
        entry: .venv/bin/python -m pytest -q tests/test_layers.py
        language: system
        pass_filenames: false
        types: [python]
