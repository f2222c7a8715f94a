"""Reports: JSON statistics, Table 4-4 style text, figures."""
