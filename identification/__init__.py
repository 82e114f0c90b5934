"""Multi-experiment grey-box identification of the EHSA model against bench runs."""
