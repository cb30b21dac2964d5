"""Exact derivatives of every result by the implicit function theorem, on every domain."""
