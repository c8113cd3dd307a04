"""The report's Jinja2 templates and style sheet (data, read by hiscli.report.html)."""
