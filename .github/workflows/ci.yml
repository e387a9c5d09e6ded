# What .ci/run runs, on a hosted runner: the fast tier (no robot compile) on every push and pull request, the full
# suite (the README's test command) every night and by hand. Python 3.11, CPU only.
name: ci
on:
  push:
  pull_request:
  schedule:
    - cron: "17 2 * * *"
  workflow_dispatch:
jobs:
  fast:
    if: github.event_name == 'push' || github.event_name == 'pull_request'
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - run: python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]"
      - run: . .venv/bin/activate && ruff check . && ruff format --check . && codespell && pyright
      - run: . .venv/bin/activate && pytest -q -n 2 --dist loadgroup -m "not slow"
  full:
    if: github.event_name == 'schedule' || github.event_name == 'workflow_dispatch'
    runs-on: ubuntu-latest
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - run: sudo bash .ci/run
