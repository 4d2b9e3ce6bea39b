"""What a run leaves behind: telemetry, merged cloud, filled alpha shape, metrics, plots, summary.

Nothing here imports py_trees or a backend: the run-directory writer is fed plain values by the CLI's
recorder, and every derived file can be regenerated from the recorded ones (``flie-bt report RUN_DIR``
calls :func:`rebuild_summary`). matplotlib is imported only when plots are drawn. See docs/report.md.
"""

from flie_bt.report.ply import PlyData, read_ply, write_ply
from flie_bt.report.run_dir import RunDirWriter, default_run_dir
from flie_bt.report.shape import AlphaShape, ShapeParams, alpha_shape, write_shape
from flie_bt.report.summary import ReportParams, compute_summary, format_summary, rebuild_summary
from flie_bt.report.telemetry import COLUMNS, Telemetry, TelemetryWriter, read_telemetry
from flie_bt.report.truth import StructureTruth, load_truth, save_truth, truth_from_world

__all__ = [
    "COLUMNS",
    "AlphaShape",
    "PlyData",
    "ReportParams",
    "RunDirWriter",
    "ShapeParams",
    "StructureTruth",
    "Telemetry",
    "TelemetryWriter",
    "alpha_shape",
    "compute_summary",
    "default_run_dir",
    "format_summary",
    "load_truth",
    "read_ply",
    "read_telemetry",
    "rebuild_summary",
    "save_truth",
    "truth_from_world",
    "write_ply",
    "write_shape",
]
