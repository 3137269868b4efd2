"""DDS Security for the graph: keystores in SROS2's layout, the governance and the graph's permissions."""
