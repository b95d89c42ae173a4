# On every push and pull request: the test command of README.md's Quick start (.ci/run runs it verbatim).
name: ci
on:
  push:
  pull_request:
jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: test suite
        run: bash .ci/run
