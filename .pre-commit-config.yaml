# Checks before a commit: `pre-commit install` once (or `pre-commit run --all-files` by hand).
# The ruff hook's rev is the ruff version the tree is formatted with (`ruff --version`): raise
# it when the installed ruff changes, or the hook and `ruff check .` may disagree.
# mypy runs from the project's environment (`pip install -e ".[test]"` brings it) on the
# files that pyproject.toml's [tool.mypy] lists, the env library's public API.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8
    hooks:
      - id: ruff-check
        args: [--fix]
      - id: ruff-format
  - repo: local
    hooks:
      - id: mypy
        name: mypy (the env library's public API)
        entry: mypy
        language: system
        types: [python]
        files: ^massprops_env/
        pass_filenames: false
