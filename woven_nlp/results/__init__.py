"""A row per converged state: its columns, validity, the sweep's result and the files of a verb's output set."""
