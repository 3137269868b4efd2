"""Fault injection: a hostile peer on the episode's domain (:mod:`.hostile`)."""
