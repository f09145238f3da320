"""The contracts between the layers, in one torch-free place: import them from here.

- :mod:`~mtnav.contracts.observation`: the observation's layout (image, detection and object rows, the columns of
  box, confidence and target indicator), the memories' widths and capacities;
- :mod:`~mtnav.contracts.metrics`: the metric names of episodes, aggregates and tables;
- :mod:`~mtnav.contracts.zeroshot`: MT-ZS's seen/unseen class splits;
- :mod:`~mtnav.contracts.thinkings`: each thinking's name, reward term, metric and options (:class:`ThinkingSpec`),
  the registry the model config reads;
- :mod:`~mtnav.contracts.sensors`: every observation key as a :class:`Sensor`, the env's own and those a thinking
  adds (the registry the spaces, both envs and the model's synthetic observations read);
- :mod:`~mtnav.contracts.plugins`: what a thinking of another package adds (its reward term, its episode metric)
  and how it is found (the ``mtnav.thinkings`` entry points).

Nothing here imports more than :mod:`mtnav.constants`, so any layer may use it, and the command line and the
configs stay free of torch.
"""

from mtnav.contracts.metrics import *  # noqa: F401,F403
from mtnav.contracts.metrics import __all__ as _metrics
from mtnav.contracts.observation import *  # noqa: F401,F403
from mtnav.contracts.observation import __all__ as _observation
from mtnav.contracts.plugins import *  # noqa: F401,F403
from mtnav.contracts.plugins import __all__ as _plugins
from mtnav.contracts.sensors import *  # noqa: F401,F403
from mtnav.contracts.sensors import __all__ as _sensors
from mtnav.contracts.thinkings import *  # noqa: F401,F403
from mtnav.contracts.thinkings import __all__ as _thinkings
from mtnav.contracts.zeroshot import *  # noqa: F401,F403
from mtnav.contracts.zeroshot import __all__ as _zeroshot

__all__ = [*_observation, *_metrics, *_zeroshot, *_thinkings, *_plugins, *_sensors]
