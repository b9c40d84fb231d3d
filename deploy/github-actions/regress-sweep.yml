# A large `bench regress` sweep as a GitHub Actions matrix: PARTS jobs each run one share of the
# (case, seed) pairs (`--partition K/PARTS`), then one job merges the parts into the reports the
# unpartitioned run writes, byte for byte (`--merge`), and fails if any check fails.
#
# Copy to .github/workflows/ and start it from the Actions tab (workflow_dispatch). Keep the
# matrix's `part` list equal to 1..PARTS, and the part and merge commands' scenario paths,
# --set and --seeds identical (the merge refuses parts of another run).
# tests/deploy.rs checks this file: it parses, and its bench command lines parse.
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
  CARGO_TERM_COLOR: never

jobs:
  part:
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        part: [1, 2, 3, 4, 5, 6, 7, 8]
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: Build the bench
        run: cargo build --release --bin bench
      - name: Run part ${{ matrix.part }} of ${{ env.PARTS }}
        run: ./target/release/bench regress scenarios/ --seeds ${{ inputs.seeds }} --partition ${{ matrix.part }}/${{ env.PARTS }} --reports parts
      - uses: actions/upload-artifact@v4
        with:
          name: regress-part-${{ matrix.part }}
          path: parts/regress.part-*.json
          if-no-files-found: error

  merge:
    needs: part
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: Build the bench
        run: cargo build --release --bin bench
      - uses: actions/download-artifact@v4
        with:
          pattern: regress-part-*
          path: parts
          merge-multiple: true
      - name: Merge the parts and check the bands
        run: ./target/release/bench regress scenarios/ --seeds ${{ inputs.seeds }} --merge parts/regress.part-*.json
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: regress-report
          path: |
            reports/regress.md
            reports/regress.json
