"""Rig recordings and the fit of rig parameters to them (pure Python)."""
