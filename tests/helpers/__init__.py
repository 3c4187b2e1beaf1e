"""Helpers the test modules import (`from helpers.stages import write_stage`); conftest.py keeps
only pytest hooks and fixtures."""
