"""Controllers: LQR and gains, balance."""
