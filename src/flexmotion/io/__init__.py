"""Configuration schemas and loading, and result writers."""
