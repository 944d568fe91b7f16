"""Exporters: USD bout animations."""
