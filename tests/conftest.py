"""Strict test configuration: float64 everywhere, and rank promotion raises.

A persistent compilation cache keeps the suite's JAX compile time down when tests are rerun.
"""
import os

os.environ.setdefault("JAX_ENABLE_X64", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
