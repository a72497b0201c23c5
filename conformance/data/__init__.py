"""Declarations read by the rest of the package (frame layout, profiles, hand model)."""
