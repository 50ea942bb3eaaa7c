"""The certify pipeline: the stages, their typed products, and the chain that runs them."""
