"""Pictures and reports: top-down maps, contact sheets, tables and plots."""
