"""The core every stage may use: errors and exit codes, exact rational arithmetic,
resource limits of a command, and owned output folders."""
