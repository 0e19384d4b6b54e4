"""The runtime file of a trained network and the numpy-only runtime that evaluates it.

This is what a boat loads: Python 3.9, numpy only, never torch. Policies (options-BC, vanilla BC)
and reward networks share the one file format of `splash.runtime.model_file`.
"""
from splash.runtime.layout import layout_mismatch, obs_layout
from splash.runtime.model_file import (FORMAT, KINDS, RUNTIME_VERSION, RuntimeFileError, RuntimeModel,
                                       load_model, save_model)

__all__ = ["FORMAT", "KINDS", "RUNTIME_VERSION", "RuntimeFileError", "RuntimeModel", "layout_mismatch",
           "load_model", "obs_layout", "save_model"]
