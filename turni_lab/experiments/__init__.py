"""The thesis's experiments: sweeps (process pool or Ray), chapter 4/5/6 figures and reports, benchmarks."""
