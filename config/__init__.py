"""The default configs (TOML), shipped as the package `learner.config_data`.

This directory is the one copy in the repository; the learner reads it with
importlib.resources (learner/configs.py), rt_ctrl finds it as described in docs/rt_ctrl.md.
"""
