"""Helpers shared by the test modules (no tests here): ros, bags, rerun, disk,
sensors. One copy each, imported as ``from support.<module> import ...``."""
