"""The live view: a Foxglove WebSocket server of the graph's topics (:mod:`.live`), its scene and its layout."""
