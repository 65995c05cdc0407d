"""Declare a table of ROS parameters with typed, ranged descriptors.

A table maps ``name -> (default, description, (min, max) or None, read_only)``.
A default of ``list`` declares a string array (empty unless overridden).
One implementation for every node: it lives beside the output stage's shared
parameters in :mod:`hasel_driver.nodes.output_params`; re-exported here.
"""
from __future__ import annotations

from hasel_driver.nodes.output_params import declare_table, descriptor

__all__ = ["declare_table", "descriptor"]
