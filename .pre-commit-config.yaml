# `pre-commit install` once; then ruff (the version environment.lock pins) checks every commit.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
