"""Offline analysis of recorded runs: metrics, figures (Fig. 2/3), the guarantee check."""
