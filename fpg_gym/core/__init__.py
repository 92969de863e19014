"""Task-free helpers: grid geometry, statistics, raster drawing and replay-buffer I/O.

Nothing here imports torch, a task, the evaluation runner or the policies.
"""
