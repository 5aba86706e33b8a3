"""Human-readable views of scores and results: text tables, SVG staffs."""
