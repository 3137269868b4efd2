"""Starting an episode's node graph (:mod:`.launcher`) and its live status line (:mod:`.progress`)."""
