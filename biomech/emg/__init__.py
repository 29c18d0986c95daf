"""EMG: processing (:mod:`.processing`), comparison with model activations (:mod:`.comparison`),
EMG-driven joint moments and gain calibration (:mod:`.driven`). Reading is in :mod:`biomech.io.emg`;
EMG-informed static optimization is the ``tracking`` option of the static-optimization formulations."""
