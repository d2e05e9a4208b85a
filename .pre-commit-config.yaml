# pre-commit hooks: `pip install pre-commit && pre-commit install`, then they run on every
# commit; `pre-commit run --all-files` runs them on the whole tree. The hooks are local
# Python hooks installed from PyPI at pinned versions (ruff as in constraints.txt), so
# they check exactly what `make lint` checks.
default_language_version:
  python: python3

repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (lint)
        entry: ruff check --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
        require_serial: true

      - id: ruff-format
        name: ruff-format
        entry: ruff format --force-exclude
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types_or: [python, pyi]
        require_serial: true

      - id: codespell
        name: codespell
        entry: codespell
        language: python
        additional_dependencies: ["codespell==2.4.3"]
        types: [text]
        # settings (skipped paths, accepted words) in [tool.codespell] of pyproject.toml

      # Types of the public packages. Third-party libraries are not installed in the
      # hook's environment, so their types count as Any. The disabled error codes are the
      # baseline that the tree does not pass yet; delete one at a time as it is fixed.
      - id: mypy
        name: mypy (public packages)
        entry: mypy
        language: python
        additional_dependencies: ["mypy==2.5.0"]
        types: [python]
        files: ^swarm_marl/
        args:
          - --ignore-missing-imports
          - --follow-imports=silent
          - --python-version=3.11
          - --no-error-summary
          - --disable-error-code=arg-type
          - --disable-error-code=assignment
          - --disable-error-code=attr-defined
          - --disable-error-code=call-arg
          - --disable-error-code=call-overload
          - --disable-error-code=dict-item
          - --disable-error-code=index
          - --disable-error-code=misc
          - --disable-error-code=return-value
          - --disable-error-code=type-var
          - --disable-error-code=union-attr
          - --disable-error-code=valid-type
          - --disable-error-code=var-annotated
