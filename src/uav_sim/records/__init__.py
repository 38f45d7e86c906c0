"""Recorded missions: MCAP bag reading and writing, split files and the bag-writer process."""
