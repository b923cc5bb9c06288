"""Configuration: the files spacebot reads, as typed dataclasses.

Every file (system, task, mass model, dispersions) is described once, loaded
with Drake's ``yaml_load_typed`` (unknown keys are errors) and checked, with
errors naming the file, the key and the value.  Modules: `files` (the
package's model URLs and typed loading), `system` (system files), `task`
(task files), `studies` (sizing's mass model, Monte Carlo dispersions).
"""

from spacebot.config.files import (
    DEFAULT_SYSTEM_URL,
    MODELS_DIR,
    PACKAGE_XML,
    REFERENCE_TASK_URL,
    resolve_url,
)
from spacebot.config.studies import (
    DEFAULT_DISPERSIONS_URL,
    DEFAULT_MASS_MODEL_URL,
    DispersionConfig,
    MassModelConfig,
    load_dispersion_config,
    load_mass_model,
)
from spacebot.config.system import SystemConfig, load_system_config
from spacebot.config.task import FRAMES, MODES, TaskConfig, load_task_config

__all__ = [
    "DEFAULT_DISPERSIONS_URL",
    "DEFAULT_MASS_MODEL_URL",
    "DEFAULT_SYSTEM_URL",
    "DispersionConfig",
    "FRAMES",
    "MODELS_DIR",
    "MODES",
    "MassModelConfig",
    "PACKAGE_XML",
    "REFERENCE_TASK_URL",
    "SystemConfig",
    "TaskConfig",
    "load_dispersion_config",
    "load_mass_model",
    "load_system_config",
    "load_task_config",
    "resolve_url",
]
