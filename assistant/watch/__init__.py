"""Watching and recording the bus: the Foxglove live view, MCAP recordings and their replay."""
