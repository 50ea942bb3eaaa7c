"""Routes to a simulation function: the LMI, local (sector), SOS and empirical routes."""
