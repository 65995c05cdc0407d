# pre-commit (https://pre-commit.com): `pre-commit install` once, then these run on every
# commit. The hooks are local and use the workspace's own pinned tools in .venv (run
# `bash scripts/setup.sh` first), so nothing is downloaded and the versions match CI.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check (pyproject.toml)
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy on the pure cores (scripts/lint.sh)
        entry: bash scripts/lint.sh --mypy-only
        language: system
        pass_filenames: false
        types: [python]
