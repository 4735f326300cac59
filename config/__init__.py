"""The default configs (TOML), shipped as the package `wampaths.config_data`.

This directory is the one copy in the repository; the learner and can_mock read it with
importlib.resources (wampaths/locate.py), rt_ctrl finds it as described in docs/rt_ctrl.md.
"""
