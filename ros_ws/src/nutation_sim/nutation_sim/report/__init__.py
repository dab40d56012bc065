"""Analysis and reports: telemetry against predictions, figures, the paper's claims."""
