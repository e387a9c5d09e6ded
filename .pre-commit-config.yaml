# pre-commit (https://pre-commit.com): `pip install pre-commit && pre-commit install`. The hooks run the tools of the
# project's own environment (`pip install -e ".[test]"`: the pinned ruff, codespell and pyright), the same as .ci/run.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check --force-exclude
        language: system
        types: [python]
      - id: codespell
        name: codespell
        entry: codespell
        language: system
        types: [text]
      - id: pyright
        name: pyright
        entry: pyright
        language: system
        types: [python]
        pass_filenames: false
