"""MCAP recordings: the recorder node, reading them back, replay, report, trace and renders (PNG, GIF, MP4)."""
