"""Scenes: the parameter table, built-in scenes and scene files."""
