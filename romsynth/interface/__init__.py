"""Interface synthesis: the tracking controller k when the problem asks for it."""
