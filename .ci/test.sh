python3 -m venv .venv-test && . .venv-test/bin/activate && pip install '.[test]' && python -m pytest
