"""BenchMARL training: the MARL benchmark (:mod:`.benchmark`), its tasks by name
(:mod:`.tasks`, :mod:`.wrapped`) and its report (:mod:`.report`); the ``marl`` extra."""
