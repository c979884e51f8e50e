"""Analysis: run metrics and plots. May import every lower layer."""
