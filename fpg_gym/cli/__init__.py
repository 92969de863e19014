"""The ``fpg-gym`` command line, one module per command group (see :mod:`fpg_gym.cli.main`).

Nothing heavy is imported here: each command imports what it needs when it runs.
"""
