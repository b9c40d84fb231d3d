# A large `bench regress` sweep as a GitHub Actions matrix: PARTS jobs each run one share of the
# (case, seed) pairs (`--partition K/PARTS`), then one job merges the parts into the reports the
# unpartitioned run writes, byte for byte (`--merge`), and fails if any check fails. The merge
# writes the verdicts as JUnit XML (`--junit`), which a test-report step shows as the run's
# checks (one per scenario case and band, grouped by scenario file), and appends the Markdown
# table to the job's step summary ($GITHUB_STEP_SUMMARY).
#
# Copy to .github/workflows/ and start it from the Actions tab (workflow_dispatch). Keep the
# matrix's `part` list equal to 1..PARTS, and the part and merge commands' scenario paths,
# --set and --seeds identical (the merge refuses parts of another run).
# tests/it/deploy.rs checks this file: it parses, its bench command lines parse, and it passes
# actionlint (with shellcheck on its run: scripts).
name: qcbench regress sweep

on:
  workflow_dispatch:
    inputs:
      seeds:
        description: "seeds per scenario (bench regress --seeds N)"
        required: true
        default: "100"

env:
  PARTS: 8
  # The input reaches the shell as a variable, never spliced into the script's text.
  SEEDS: ${{ inputs.seeds }}
  CARGO_TERM_COLOR: never

permissions:
  contents: read

jobs:
  part:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        part: [1, 2, 3, 4, 5, 6, 7, 8]
    steps:
      - uses: actions/checkout@v5
      - uses: dtolnay/rust-toolchain@stable
      - name: Build the bench
        run: cargo build --release --bin bench
      - name: Run part ${{ matrix.part }} of ${{ env.PARTS }}
        run: ./target/release/bench regress scenarios/ --seeds "$SEEDS" --partition ${{ matrix.part }}/${{ env.PARTS }} --reports parts
      - uses: actions/upload-artifact@v6
        with:
          name: regress-part-${{ matrix.part }}
          path: parts/regress.part-*.json
          if-no-files-found: error

  merge:
    needs: part
    runs-on: ubuntu-latest
    permissions:
      contents: read
      # The test-report step publishes the JUnit results as a check run.
      checks: write
    steps:
      - uses: actions/checkout@v5
      - uses: dtolnay/rust-toolchain@stable
      - name: Build the bench
        run: cargo build --release --bin bench
      - uses: actions/download-artifact@v7
        with:
          pattern: regress-part-*
          path: parts
          merge-multiple: true
      - name: Merge the parts and check the bands
        run: ./target/release/bench regress scenarios/ --seeds "$SEEDS" --merge parts/regress.part-*.json --junit reports/regress.junit.xml
      - name: Publish the checks (JUnit)
        if: always()
        uses: mikepenz/action-junit-report@v5
        with:
          report_paths: reports/regress.junit.xml
          check_name: qcbench regress
          require_tests: true
      - uses: actions/upload-artifact@v6
        if: always()
        with:
          name: regress-report
          path: |
            reports/regress.md
            reports/regress.json
            reports/regress.junit.xml
