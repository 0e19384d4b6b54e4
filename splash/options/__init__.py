"""The paper's seven options (behavioural primitives) and options-level policies.

``OPTIONS`` order is the option index everywhere (demonstrations, BC outputs, runtime files).
Boat code: Python 3.9, numpy only.
"""
from splash.options.geometry import (LOW_LEVEL_ACTIONS, OPTION_INDEX, OPTIONS, OptionView,
                                     commands_to_actions, option_actions, option_commands)
from splash.options.policy import FixedOption, OptionLevelPolicy

__all__ = ["LOW_LEVEL_ACTIONS", "OPTIONS", "OPTION_INDEX", "FixedOption", "OptionLevelPolicy",
           "OptionView", "commands_to_actions", "option_actions", "option_commands"]
