"""Studies at scale: many variants of a scene over any executor, resumable.

>>> from woven_nlp.study import load_study, run_study
>>> run = run_study(load_study("study.toml"), "study-out")      # doctest: +SKIP
>>> run.table["du_warp_m@20N"], run.table.to_pandas()            # doctest: +SKIP

:mod:`.study_file` reads and checks the study file, :mod:`.sampling` makes the
variants, :mod:`.worker` solves chunks of them on cached built problems,
:mod:`.outputs` says what is kept, :mod:`.table` writes the tables,
:mod:`.folder` checks what an earlier run left in the output folder and locks it,
:mod:`.run` drives an executor (:mod:`.dask_executor` a Dask cluster's),
:mod:`.figures` draws the summaries.
"""

from .run import Progress, StudyRun, default_executor, run_study
from .sampling import variants
from .study_file import Outputs, Study, StudyError, Variation, load_study, loads_study
from .table import StudyTable

__all__ = ["Outputs", "Progress", "Study", "StudyError", "StudyRun", "StudyTable",
           "Variation", "default_executor", "load_study", "loads_study", "run_study",
           "variants"]
