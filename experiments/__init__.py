"""The paper's experiments, one module each, run by `krr-assistant bench NAME`.

Each module defines `NAME`, `DEFAULT_TRIALS`, a one-line `SUMMARY` and
`run(ctx: BenchContext) -> BenchResult` (see `experiments.common`).
"""
