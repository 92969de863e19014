"""Task-free helpers: grid geometry, statistics, raster drawing, replay-buffer I/O and the row journal of `--resume`.

Nothing here imports torch, a task, the evaluation runner or the policies.
"""
