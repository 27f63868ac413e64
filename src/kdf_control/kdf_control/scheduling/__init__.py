"""Design-time scheduling: parameter synthesis (paper eq. 8), the tables of eccentricity and
phase over speed and load, and their lookup (pure Python)."""
