# .github/workflows/quad-mj.yml: a controller's regression gate (docs/ci.md).
name: quad-mj
on: [push, pull_request]
jobs:
  gate:
    runs-on: ubuntu-latest
    env:
      QUAD_MJ_CACHE_DIR: ${{ runner.temp }}/quad-mj   # the compiled kernels, cached between jobs
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with: {python-version: "3.11"}
      - run: pip install .
      - id: key   # the cache folder's name: a hash of quad-mj's sources (docs/speed.md)
        run: echo "key=$(python -c 'from quad_mj.jit import cache_dir; print(cache_dir().rsplit("/", 1)[1])')" >> "$GITHUB_OUTPUT"
      - uses: actions/cache@v4
        with:
          path: ${{ env.QUAD_MJ_CACHE_DIR }}
          key: quad-mj-${{ runner.os }}-${{ runner.arch }}-py3.11-${{ steps.key.outputs.key }}
      - run: OUT=runs/ci bash examples/ci/check.sh     # the summary goes to $GITHUB_STEP_SUMMARY
      - if: always()
        uses: actions/upload-artifact@v4
        with: {name: quad-mj-ci, path: "runs/ci*"}
      - if: always()
        uses: mikepenz/action-junit-report@v4          # any JUnit reader shows runs/ci.junit.xml
        with: {report_paths: runs/ci.junit.xml}
