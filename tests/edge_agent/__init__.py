"""Tests of the truck side."""
