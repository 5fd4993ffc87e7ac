"""studies: scenarios, the parameter-study runner, metrics, the paper's figures and reports.

Public names
------------
ScenarioConfig, StudyConfig, load_study
    One run's configuration; a study (base runs + grid/zip variations, seed); a study from TOML.
run_study, read_results
    Run a study (serial, processes or MPI; resumable) into a directory; its ``results.csv`` as a DataFrame.
register, run_scenario
    Register a scenario function under a name; run one configuration through the registry.
"""

from lambda_exu._lazy import lazy_exports

_EXPORTS = {
    "ScenarioConfig": "studies.config",
    "StudyConfig": "studies.config",
    "load_study": "studies.config",
    "run_study": "studies.runner",
    "read_results": "studies.runner",
    "register": "studies.scenarios",
    "run_scenario": "studies.scenarios",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
