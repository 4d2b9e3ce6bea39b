"""What a run leaves behind: telemetry, merged cloud, filled alpha shape, metrics, plots, summary.

Nothing here imports py_trees or a backend: the recorder is fed plain values by the CLI, and every
file it writes can be regenerated from the others (``flie-bt report RUN_DIR``).
"""
