"""What a run writes (stage 6): the recorder of the loop (:mod:`~rhcsumo.output.recorder`) and
the request life cycles (:mod:`~rhcsumo.output.tracking`), the metrics as pure functions
(:mod:`~rhcsumo.output.metrics`), the summary (:mod:`~rhcsumo.output.summary`), the manifest
(:mod:`~rhcsumo.output.manifest`), the run folder's plumbing (:mod:`~rhcsumo.output.rundir`) and
the plant held against the traces (:mod:`~rhcsumo.output.plant`)."""
