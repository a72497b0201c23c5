"""Reports of a suite run: terminal, JSON (docs/report-schema.json), JUnit XML and HTML."""
