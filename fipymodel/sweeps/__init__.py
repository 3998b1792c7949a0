"""Parametric studies: many scenes, one Dataset with the swept parameters as dimensions."""
