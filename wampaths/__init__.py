"""Where the project's programs find its files: the default configs, libwamsim, rt_ctrl.

Shared by the learner and can_mock (neither imports the other for this):

* `locate`    the packaged default configs (`wampaths.config_data`), the checkout, the
              simulator library and the controller binary;
* `libwamsim` the one ctypes loader of libwamsim.so.
"""

from wampaths.libwamsim import load_libwamsim
from wampaths.locate import config_dir, config_file, rt_ctrl_binary, sim_library, source_root

__all__ = ["config_dir", "config_file", "source_root", "sim_library", "rt_ctrl_binary", "load_libwamsim"]
