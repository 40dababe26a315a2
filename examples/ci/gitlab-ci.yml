# .gitlab-ci.yml: a controller's regression gate (docs/ci.md).
quad-mj:
  image: python:3.11
  variables:
    QUAD_MJ_CACHE_DIR: "$CI_PROJECT_DIR/.quad-mj-cache"  # the compiled kernels, cached between jobs
  cache:
    key: {files: [pyproject.toml, src/quad_mj/jit.py]}
    paths: [.quad-mj-cache/]
  script:
    - pip install .
    - OUT=runs/ci bash examples/ci/check.sh
  artifacts:
    when: always
    paths: ["runs/ci*"]
    reports:
      junit: runs/ci.junit.xml
