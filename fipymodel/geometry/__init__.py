"""Shapes, the masked grid and its checks: the floor every other layer stands on."""
