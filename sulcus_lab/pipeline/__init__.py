"""An experiment folder into ``processed/``: :mod:`.process` (the stages and the
orchestration), :mod:`.stages_video` (caustic, high-speed and beads stages),
:mod:`.results` (``open_results``: reading it back), :mod:`.demo` and :mod:`.report`
(the bundled sample end to end)."""
