"""Suite-wide plugins: tests/no_skips.py fails a CI run (``FLIE_BT_NO_SKIPS=1``) that skipped a test."""

pytest_plugins = ["no_skips"]
