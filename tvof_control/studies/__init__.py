"""Design studies: parameter sweeps and Monte Carlo, serial or on dask.distributed.

>>> import tvof_control as tv
>>> study = tv.Study(build, grid={"sigma": [0.05, 0.1]}, seeds=range(4))   # doctest: +SKIP
>>> ds = study.run(executor=2, store="study.zarr", progress=True)          # doctest: +SKIP

* :class:`Study` -- the definition (``build(params, seed) -> Scenario``, a grid,
  samples, seeds, metrics) and its runner (:meth:`Study.run`);
* :data:`METRICS` -- the built-in metrics (definition and units;
  :func:`describe_metrics`), :func:`study_metric` to declare user metrics;
* :class:`LatinHypercube`, :class:`RandomUniform` -- samplers;
* :class:`ScenarioFile` -- a build function from a scenario file and dotted-key
  overrides; :func:`load_study` reads a study file (TOML);
* :func:`open_study` -- a stored study as an xarray Dataset;
  :func:`to_timeresponse` -- history metrics as multi-trace TimeResponseData;
* :func:`plot_stability_chart`, :func:`plot_study`, :func:`plot_monte_carlo` -- the
  pictures (from :mod:`tvof_control.plotting.studies`, loaded on first use).

``import tvof_control`` does not import this package (nor dask, xarray, zarr);
``tv.Study`` and friends load it on first use. See :doc:`/studies`.
"""

from .errors import SkipPoint, StudyError, StudyInterrupted, StudyStoreError, StudyWarning
from .files import ScenarioFile, load_study
from .metrics import METRICS, Metric, describe_metrics, study_metric
from .samplers import LatinHypercube, RandomUniform
from .study import DEFAULT_METRICS, Study, open_study
from .timeresponse import to_timeresponse

__all__ = [
    "DEFAULT_METRICS", "LatinHypercube", "METRICS", "Metric", "RandomUniform", "ScenarioFile",
    "SkipPoint", "Study", "StudyError", "StudyInterrupted", "StudyStoreError", "StudyWarning",
    "describe_metrics",
    "load_study", "open_study", "study_metric", "to_timeresponse",
]
