"""Command-line applications built on the library."""
