"""The report: gathering the typed results (it only reads them) → findings → HTML and Markdown."""
