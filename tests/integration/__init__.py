"""Checks with third-party trainers (the `integrations` extra; see docs/other_libraries.md)."""
