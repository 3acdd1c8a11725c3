"""Studies: a base configuration swept over axes into a grid of runs, run as
isolated processes (a local pool or a dask.distributed cluster), combined into
one ``study.nc`` (DATASET.md, "One study").

A study file is TOML::

    description = "one line"
    cost = "rough cost, e.g. 3 min on 2 cores"

    [base]                      # any SimulationConfig sections and fields
    case = { nx = 100 }
    scheme = { settle_steps = 2000 }
    output = { t_star_end = 6.0 }

    [axes]                      # the grid is the product of the axes
    density = [[1000.0, 1025.0], [910.0, 1000.0]]   # (light, heavy) pairs
    "case.nx" = [100, 200]                        # any "section.field"

    [[extra]]                   # points added to the grid (optional)
    density = [910.0, 1000.0]
    "case.depth_ratio" = 0.5
"""

from .study_dataset import (
    OTHER_CONFIGURATION,
    config_as_run_by_its_version,
    open_study,
    run_file_complete,
    run_file_problem,
    write_study_dataset,
)
from .study_file import (
    AXIS_DIMENSIONS,
    BUILT_IN_AXES,
    STUDY_DIMS,
    STUDY_KEYS,
    Study,
    StudyPoint,
    apply_values,
    axis_dimension,
    load_study,
    make_run_id,
    resolve_study,
    study_files,
)
from .study_runner import (
    STUDY_LOCK,
    Launcher,
    RunOutcome,
    StudyProgress,
    execute_point,
    run_study,
)

__all__ = [
    "AXIS_DIMENSIONS",
    "BUILT_IN_AXES",
    "OTHER_CONFIGURATION",
    "STUDY_DIMS",
    "STUDY_KEYS",
    "STUDY_LOCK",
    "Launcher",
    "RunOutcome",
    "Study",
    "StudyPoint",
    "StudyProgress",
    "apply_values",
    "axis_dimension",
    "config_as_run_by_its_version",
    "execute_point",
    "load_study",
    "make_run_id",
    "open_study",
    "resolve_study",
    "run_file_complete",
    "run_file_problem",
    "run_study",
    "study_files",
    "write_study_dataset",
]
