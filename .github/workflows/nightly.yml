# Every night (and on demand): the full test suite, then its nightly tier (the reproducibility checks of
# shipped artifacts that take minutes, `-m nightly`), then the regression suite against the stored baseline;
# the JUnit report and the HTML page of what moved are uploaded whatever the outcome.
# The commands are the README's ("Nightly regression").
name: nightly
on:
  schedule:
    - cron: "17 3 * * *"
  workflow_dispatch:
jobs:
  regress:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install
        run: python3 -m venv .venv && .venv/bin/pip install -e '.[test]'
      - name: full test suite
        run: .venv/bin/python -m pytest
      - name: nightly tests (a critic retrained and compared with the shipped one; open-loop fidelity over the whole envelope grid)
        run: .venv/bin/python -m pytest -m nightly
      - name: regression against the baseline
        run: .venv/bin/harness regress regression/nightly.yaml --baseline regression/baseline --out runs/regress --junit runs/regress.junit.xml
      - name: upload the reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-regression
          path: |
            runs/regress.junit.xml
            runs/regress/report.html
          if-no-files-found: warn
