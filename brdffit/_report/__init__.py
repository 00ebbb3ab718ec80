"""Reports: figures, report pages and renderer export."""
