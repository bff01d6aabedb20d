"""Rendering with moderngl: one renderer for windows and headless frames."""
